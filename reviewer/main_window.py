"""The reviewer's main window: it lays the panels out, keeps them on one frame and one selection,
and turns commands (menus, toolbar, keys) into requests; it holds no fusion logic itself.

Errors stay in the window: a folder or frame that cannot be read is named in the message bar
and in the panels, and the window goes on with the others.
"""

from __future__ import annotations

import gc
from html import escape
from pathlib import Path

from PySide6.QtCore import QEvent, Qt, QTimer, Signal
from PySide6.QtGui import QAction, QCloseEvent, QKeySequence
from PySide6.QtWidgets import (
    QDialog,
    QHBoxLayout,
    QInputDialog,
    QLabel,
    QMainWindow,
    QPushButton,
    QSplitter,
    QTabWidget,
    QTextBrowser,
    QVBoxLayout,
    QWidget,
)

from fusion_core.errors import FusionReviewError
from fusion_core.evaluation.findings import Finding
from fusion_core.model import Candidate
from fusion_core.render import BevView
from fusion_core.render.style import BACKGROUND_COLOUR, ROLE_COLOURS
from fusion_core.whatif.margins import step
from reviewer import commands, explain, zoom
from reviewer.adapt_action import AdaptAction
from reviewer.bev_editor import BevEditor
from reviewer.box_form import BoxForm
from reviewer.camera_panel import CameraPanel
from reviewer.decision_panel import DecisionPanel
from reviewer.frame_lists import DroppedList, FindingsList
from reviewer.frame_source import FrameFlags, FrameSource, LoadedFrame
from reviewer.loader import FrameLoader, FrameOpened, ViewRequest
from reviewer.model import (
    CANDIDATE,
    COMPLETED,
    FOLLOW,
    FRAME,
    LAYERS,
    REVIEW,
    SCENE,
    SELECTION,
    ModelEvent,
    ReviewerModel,
)
from reviewer.navigator import FrameNavigator
from reviewer.object_table import ObjectTable
from reviewer.open3d_viewer import open_viewer
from reviewer.picking import nearest_point
from reviewer.playback import Playback
from reviewer.review_actions import ReviewActions
from reviewer.scene3d_panel import Scene3DPanel
from reviewer.side_views import BoxSidePanel
from reviewer.track_actions import TrackActions

WINDOW_SIZE_PX = (1600, 1000)
REFUSAL_SHOWN_MS = 10_000  # how long the message bar says why a command did nothing
WHILE_PLAYING = "shown when the drive pauses"  # the side views and the decision panel, playing


class MessageBar(QWidget):
    """A strip over the top of ``parent`` with the latest message: it covers the panels, never
    moves them, and goes when closed or replaced, when the window leaves the frame it is about,
    or (``for_ms``) after that long."""

    def __init__(self, parent: QWidget):
        super().__init__(parent)
        self.label = QLabel()
        self.label.setWordWrap(True)
        self.label.setTextInteractionFlags(Qt.TextInteractionFlag.TextSelectableByMouse)
        close = QPushButton("×")
        close.setFixedWidth(28)
        close.clicked.connect(self.hide)
        layout = QHBoxLayout(self)
        layout.setContentsMargins(8, 4, 4, 4)
        layout.addWidget(self.label, 1)
        layout.addWidget(close)
        self.setStyleSheet("MessageBar { background: #f8d7da; } QLabel { color: #58151c; }")
        self.setAttribute(Qt.WidgetAttribute.WA_StyledBackground)
        self._expiry = QTimer(self, singleShot=True)
        self._expiry.timeout.connect(self.hide)
        parent.installEventFilter(self)
        self.hide()

    def show_message(self, text: str, for_ms: int | None = None) -> None:
        self.label.setText(text)
        self._place()
        self.show()
        self.raise_()
        if for_ms is None:
            self._expiry.stop()
        else:
            self._expiry.start(for_ms)

    def text(self) -> str:
        return self.label.text() if self.isVisible() else ""

    def eventFilter(self, watched, event) -> bool:
        if event.type() == QEvent.Type.Resize and self.isVisible():
            self._place()
        return False

    def _place(self) -> None:
        width = self.parentWidget().width()
        height = self.layout().heightForWidth(width)
        self.setGeometry(0, 0, width, height if height > 0 else self.sizeHint().height())


class MainWindow(QMainWindow):
    """The window over one run: ``dataset`` the KITTI root it was fused from, ``results`` the
    run folder, ``labels_dir`` the ground truth (None: the dataset's own); it opens
    ``frame_id`` (default the first) with ``select`` selected. Corrections are journalled as
    ``annotator`` (default ``$USER``). ``source``: those folders already opened; ``scene_3d``
    False: the 3D view starts off."""

    settled = Signal()  # nothing is loading or rendering any more
    views_shown = Signal(str)  # frame id: its camera and bird's-eye views are drawn

    def __init__(
        self,
        dataset: str | Path,
        results: str | Path,
        labels_dir: str | Path | None = None,
        frame_id: str | None = None,
        select: int | None = None,
        annotator: str | None = None,
        source: FrameSource | None = None,
        scene_3d: bool = True,
    ):
        super().__init__()
        self.setWindowTitle(f"fusion-review — {results}")
        self.resize(*WINDOW_SIZE_PX)
        self.model = ReviewerModel()
        self.model.scene_3d = scene_3d
        self.errors: list[str] = []  # every error shown, oldest first
        self._pending_select = select
        self._generation = 0
        self._views_due: set[str] = set()
        self.views_shown.connect(_freeze_startup_objects, Qt.ConnectionType.SingleShotConnection)
        self._scene_due = False
        self._details_due = False  # the side views and the decision panel wait for the views
        self._changed_ids: frozenset[int] = frozenset()
        self.source: FrameSource | None = source
        startup_error = None
        try:
            self.source = source or FrameSource(dataset, results, labels_dir)
        except FusionReviewError as error:
            startup_error = str(error)
        self.loader = FrameLoader(self.source, BevView(), annotator, self)
        self._settle_check = QTimer(self, singleShot=True, interval=0)
        self._settle_check.timeout.connect(self._check_settled)
        self._build_panels()
        self.scene3d.set_on(scene_3d)
        self._build_commands()
        self._connect()
        if self.source is None:
            self.report_error(startup_error)
            self.camera.show_frame(None, f"nothing to show:\n{startup_error}")
            self.scene3d.show_frame(None, message="nothing to show")
            self.statusBar().showMessage("no run open")
        else:
            self.navigator.set_frames(self.source.frame_ids)
            self.loader.scan_flags(self.source.frame_ids)
            first, problem = self._first_frame(frame_id)
            self.open_frame(first)
            if problem is not None:
                self.report_error(problem)

    # -- layout -------------------------------------------------------------------------------

    def _build_panels(self) -> None:
        self.navigator = FrameNavigator()
        self.camera = CameraPanel()
        self.bev = BevEditor(self.loader.bev_view)
        self.scene3d = Scene3DPanel(self.loader)
        self.table = ObjectTable()
        self.findings = FindingsList()
        self.dropped = DroppedList()
        self.decision = DecisionPanel()
        self.box_form = BoxForm()
        self.sides = BoxSidePanel()
        self.review_actions = ReviewActions(
            self,
            self.model,
            self.dropped.current_candidate,
            self.table.current_filter,
            self.bev.view_centre_m,
        )
        self.tracks = TrackActions(self, self.model, self.bev)
        self.playback = Playback(
            lambda: [] if self.source is None else self.source.frame_ids,
            lambda: None if self.frame is None else self.frame.frame_id,
            self.open_frame,
            self.loader.is_prepared,
            self,
        )
        self.adapting = AdaptAction(self, self.model, self.source)
        self.tabs = QTabWidget()
        self.tabs.addTab(self.table, "Objects")
        self.tabs.addTab(self.findings, "Findings")
        self.tabs.addTab(self.dropped, "Dropped")
        bev_box = QWidget()
        bev_layout = QVBoxLayout(bev_box)
        bev_layout.setContentsMargins(0, 0, 0, 0)
        bev_layout.setSpacing(2)
        self.bev_title = QLabel("Bird's-eye view (camera x → right, z ↑ forward)")
        bev_layout.addWidget(self.bev_title)
        bev_layout.addWidget(self.bev, 1)
        self.legend = QLabel(legend_html())
        self.legend.setToolTip("what the colours of the views mean")
        self.legend.setWordWrap(True)  # never widens the views' column
        self.legend.setStyleSheet(  # the views' own background, so that every swatch shows
            f"background: {_hex(BACKGROUND_COLOUR)}; color: #e0e0e0; padding: 2px 4px;"
        )
        bev_layout.addWidget(self.legend)
        views = QSplitter(Qt.Orientation.Horizontal)
        views.addWidget(bev_box)
        views.addWidget(self.scene3d)
        centre = QSplitter(Qt.Orientation.Vertical)
        centre.addWidget(self.camera)
        centre.addWidget(views)
        timeline = QSplitter(Qt.Orientation.Horizontal)
        timeline.addWidget(self.tracks.strip)
        timeline.addWidget(self.tracks.panel)
        centre.addWidget(timeline)
        right = QSplitter(Qt.Orientation.Vertical)
        right.addWidget(self.tabs)
        right.addWidget(self.box_form)
        right.addWidget(self.sides)
        right.addWidget(self.decision)
        main = QSplitter(Qt.Orientation.Horizontal)
        main.addWidget(self.navigator)
        main.addWidget(centre)
        main.addWidget(right)
        main.setStretchFactor(1, 3)  # a larger window: the views and the table grow
        main.setStretchFactor(2, 2)
        self._splitters = [  # each panel's starting share of its splitter
            (main, (0.1, 0.53, 0.37)),
            (centre, (0.32, 0.5, 0.18)),
            (timeline, (0.75, 0.25)),
            (right, (0.34, 0.08, 0.28, 0.3)),
            (views, (0.47, 0.53)),
        ]
        body = QWidget()
        layout = QVBoxLayout(body)
        layout.setContentsMargins(4, 4, 4, 4)
        layout.addWidget(main, 1)
        self.message_bar = MessageBar(body)
        self.setCentralWidget(body)
        self.statusBar().showMessage("loading…")

    def _build_commands(self) -> None:
        frame_handlers = self.review_actions.handlers()
        handlers = {
            **frame_handlers,
            **self.tracks.handlers(frame_handlers["undo"], frame_handlers["redo"]),
            **self.adapting.handlers(),
            "previous_frame": lambda: self.navigator.step(-1),
            "next_frame": lambda: self.navigator.step(1),
            "previous_unreviewed": lambda: self.navigator.step(-1, unreviewed=True),
            "next_unreviewed": lambda: self.navigator.step(1, unreviewed=True),
            "jump_to_frame": self._ask_frame,
            "next_object": lambda: self._step_object(1),
            "previous_object": lambda: self._step_object(-1),
            "next_finding": lambda: self._step_finding(1),
            "previous_finding": lambda: self._step_finding(-1),
            "set_aside": self._set_review_aside,
            "quit": self.close,
            "reset_view": self.scene3d.reset_view,
            "zoom_to_selected": self._zoom_to_selected,
            "whole_frame": self._whole_frame,
            "open3d_viewer": self._open_viewer,
            "shortcuts": self.show_shortcuts,
            "play": self.playback.toggle,
        }
        self.actions: dict[str, QAction] = {}
        menus = {name: self.menuBar().addMenu(f"&{name}") for name in commands.MENUS}
        toolbars = {}
        for menu in ("Go", "Edit"):
            toolbars[menu] = self.addToolBar(menu)
            toolbars[menu].setObjectName(menu.lower())
        for command in commands.COMMANDS:
            action = QAction(command.label, self)
            action.setShortcuts([QKeySequence(k) for k in command.keys])
            action.setToolTip(f"{command.label} ({command.keys[0]}): {command.help}")
            action.setStatusTip(command.help)
            action.triggered.connect(lambda _checked=False, run=handlers[command.id]: run())
            if command.checked is not None:
                action.setCheckable(True)
                action.setChecked(getattr(self.model.layers, command.checked))
            if command.separated:
                menus[command.menu].addSeparator()
            menus[command.menu].addAction(action)
            if command.toolbar:
                toolbars[command.menu].addAction(action)
            self.actions[command.id] = action
        self._update_actions()

    def _update_actions(self) -> None:
        self.review_actions.update_actions(self.actions)
        viewer = self.scene3d.viewer_button.isEnabled()
        self.actions["open3d_viewer"].setEnabled(viewer and self.model.frame is not None)

    def _connect(self) -> None:
        self.navigator.frame_requested.connect(self.open_frame)
        self.navigator.message.connect(lambda text: self.statusBar().showMessage(text, 5000))
        self.navigator.typing_done.connect(self.table.view.setFocus)
        self.loader.frame_loaded.connect(self._frame_loaded)
        self.loader.frame_relabelled.connect(self._frame_relabelled)
        self.loader.frame_completed.connect(self._frame_completed)
        self.loader.frame_failed.connect(self._frame_failed)
        self.loader.frame_failed.connect(lambda frame_id, _: self.playback.failed(frame_id))
        self.views_shown.connect(self.playback.shown)
        self.loader.frame_prepared.connect(self.playback.prepared)
        self.playback.playing_changed.connect(self._playing)
        self.loader.flags_ready.connect(self._flags_ready)
        self.loader.camera_rendered.connect(self._camera_rendered)
        self.loader.bev_rendered.connect(self._bev_rendered)
        self.loader.render_failed.connect(self._render_failed)
        self.loader.scene_failed.connect(self.report_error)
        self.loader.idle.connect(self._settle_check.start)
        self.model.changed.connect(self._model_changed)
        for panel in (self.table, self.camera, self.bev, self.scene3d):
            panel.picked.connect(self.model.select)
        self.table.chosen.connect(self.model.choose)
        self.findings.chosen.connect(self._finding_chosen)
        self.dropped.chosen.connect(self._candidate_chosen)
        self.scene3d.viewer_requested.connect(self._open_viewer)
        self.bev.geometry_edited.connect(self.review_actions.set_box)
        self.bev.nudged.connect(self.review_actions.nudge)
        self.box_form.edited.connect(
            lambda box: self.review_actions.set_box(self.model.selected, box)
        )
        self.sides.edited.connect(lambda box: self.review_actions.set_box(self.model.selected, box))
        self.sides.nudged.connect(lambda box: self.review_actions.nudge(self.model.selected, box))
        self.sides.set_current_box(lambda: self.model.box_of(self.model.selected))
        self.bev.box_of = self.model.box_of
        self.bev.point_chosen.connect(self._seed_point_chosen)
        self.review_actions.seed_wanted.connect(self.bev.set_seed_mode)
        self.review_actions.refused.connect(self._refused)
        self.tracks.refused.connect(self._refused)
        self.adapting.refused.connect(self._refused)
        self.adapting.done.connect(self._adapted)
        self.review_actions.advanced.connect(lambda: self._step_object(1))

    # -- frames -------------------------------------------------------------------------------

    def open_frame(self, frame_id: str) -> None:
        """Load ``frame_id`` and open its review (the current frame's is saved and closed);
        the panels keep the current frame until the new one arrives."""
        self.playback.opened(frame_id)
        self._close_review()
        self.message_bar.hide()  # what it said was about the frame left
        self.navigator.set_current(frame_id)
        self.statusBar().showMessage(f"loading frame {frame_id}…")
        self.loader.load(frame_id)

    def _first_frame(self, frame_id: str | None) -> tuple[str, str | None]:
        """The frame to open first, and why it is not ``frame_id`` (None: it is)."""
        ids = self.source.frame_ids
        if frame_id is None:
            return ids[0], None
        wanted = f"{int(frame_id):06d}" if frame_id.isdigit() else frame_id
        if wanted not in ids:
            return ids[0], f"{self.source.results}: no frame {frame_id} in this run"
        return wanted, None

    @property
    def frame(self) -> LoadedFrame | None:
        """The frame shown (the model's)."""
        return self.model.frame

    def _model_changed(self, event: ModelEvent) -> None:
        """Show what changed in the model."""
        if event.kind == FRAME and self.model.frame is not None:
            self._show_frame(self.model.frame)
        elif event.kind == COMPLETED:
            self._show_lint()
        elif event.kind == SELECTION:
            self._show_selection(self.model.selected)
        elif event.kind in (CANDIDATE, LAYERS) and self.model.frame is not None:
            self._render_views(with_scene=event.kind == LAYERS)
        elif event.kind == REVIEW and event.review is not None:
            self._review_changed(event.review)
        elif event.kind == FOLLOW:
            self.scene3d.follow_ego = self.model.follow_ego
        elif event.kind == SCENE:
            self.scene3d.set_on(self.model.scene_3d)
        self._update_actions()

    def _frame_loaded(self, opened: FrameOpened) -> None:
        frame, review = opened.frame, opened.review
        self.model.open_review(review, opened.review_file)
        if opened.problem is not None:
            self.report_error(
                f"{opened.problem} — frame {frame.frame_id} is shown without its review (view only)"
            )
        if self.model.read_only:
            take_over = " (File → Take over the frame to edit)" if self.model.holder else ""
            self.report_error(
                f"frame {frame.frame_id}: {self.model.read_only_reason}: this window may only "
                f"read it{take_over}"
            )
        self.navigator.set_review_state(frame.frame_id, self.model.review_state)
        self.bev.set_editable(self.model.writable)
        selected = self._pending_select
        if selected is None:  # the selected track's label there, as prepared
            selected = self.tracks.label_in(frame)
        self._pending_select = None
        if selected is not None and frame.label(selected) is None:
            self.report_error(f"frame {frame.frame_id}: no object {selected}")
            selected = None
        self.model.show_frame(frame, selected)
        labels = "with ground truth" if frame.has_ground_truth else "no ground truth"
        self.bev_title.setText(f"Bird's-eye view — frame {frame.frame_id} ({labels})")
        self.camera.show_frame(frame)
        self.statusBar().showMessage(
            f"frame {frame.frame_id}: {len(frame.labels)} objects, {len(frame.findings)} "
            f"findings, {len(frame.dropped)} dropped candidates"
        )

    def _show_frame(self, frame: LoadedFrame) -> None:
        """Every panel on ``frame`` (its labels as they stand) with the model's selection."""
        self.table.set_rows(frame.rows, frame.config.matching.match_distance_m)
        self.findings.set_findings(frame.findings, frame.has_ground_truth)
        self.dropped.set_candidates(frame.dropped)
        self.tabs.setTabText(1, f"Findings ({len(frame.findings)})")
        self.tabs.setTabText(2, f"Dropped ({len(frame.dropped)})")
        self.bev.show_frame(frame)
        self._show_selection(self.model.selected)

    def _review_changed(self, event) -> None:
        """The session changed (a correction, undo, redo, a take-over): show its labels."""
        self.statusBar().showMessage(event.text, 8000)
        if event.kind == "read-only":
            self.report_error(
                f"frame {self.frame.frame_id}: {event.text}; this window may only read it now"
            )
            self.bev.set_editable(False)
        elif event.kind == "reloaded":
            self.bev.set_editable(True)
            self.message_bar.hide()  # "held by …, read only" is no longer true
        self._changed_ids = event.label_ids
        self.loader.relabel(self.frame, self.model.review)
        self.navigator.set_review_state(self.frame.frame_id, self.model.review_state)

    def _frame_relabelled(self, frame: LoadedFrame) -> None:
        if self.frame is None or frame.frame_id != self.frame.frame_id:
            return
        selected, shown = self.model.selected, self.model.frame
        added = sorted(i for i in self._changed_ids if shown.label(i) is None)
        made = [i for i in added if frame.label(i) is not None]
        if made or frame.label(selected) is None:  # a label added, or one it became
            selected = made[0] if made else None
        self.model.relabelled(frame, selected)

    def _frame_completed(self, frame: LoadedFrame) -> None:
        """A frame shown incomplete, completed: shown where the frame still shows those labels
        (a correction since made the frame anew, complete)."""
        if self.frame is not None and self.frame.data is frame.data:
            self.model.completed(frame)

    def _show_lint(self) -> None:
        """The object table's lint flags and the decision panel's lint, as the frame's lint
        came."""
        frame = self.frame
        self.table.set_rows(frame.rows, frame.config.matching.match_distance_m)
        self.table.select(self.model.selected, self.model.chosen)
        if not self._details_due:
            self._show_details()

    def _close_review(self) -> None:
        """Save and close the open review (its lock given back)."""
        self.review_actions.end_burst()
        try:
            self.model.close_review()
        except FusionReviewError as error:
            self.report_error(str(error))

    def _set_review_aside(self) -> None:
        moved = self.review_actions.set_aside()
        if moved is not None and self.frame is not None:
            self.statusBar().showMessage(f"review file set aside as {moved}", 8000)
            self.open_frame(self.frame.frame_id)

    def _seed_point_chosen(self, x_m: float, z_m: float) -> None:
        if self.frame is not None:
            self.review_actions.add_from_seed(nearest_point(self.frame.data, (x_m, z_m)))

    def _playing(self, playing: bool) -> None:
        """While a drive plays, only the frame onwards is prepared, the 3D view renders each
        frame decimated (in full once it pauses), and the side views and the decision panel,
        the slowest panels to fill, wait for the frame it stops on."""
        self.loader.onwards_only = playing
        self.scene3d.set_previews_only(playing)
        if playing:
            self.sides.show_hint(WHILE_PLAYING)
            self.decision.show_hint(WHILE_PLAYING)
        elif not self._details_due:  # else once the frame asked for is drawn
            self._show_details()

    def _adapted(self, line: str) -> None:
        self.statusBar().showMessage(line, 10000)
        self.loader.scan_flags(self.source.frame_ids)  # the frames decided again

    def _refused(self, message: str) -> None:
        self.statusBar().showMessage(message, REFUSAL_SHOWN_MS)
        self.message_bar.show_message(message, REFUSAL_SHOWN_MS)

    def _frame_failed(self, frame_id: str, message: str) -> None:
        self.model.show_frame(None)
        self.report_error(message)
        self.navigator.set_failed(frame_id, message)
        text = f"frame {frame_id} could not be loaded:\n{message}"
        self.camera.show_frame(None, text)
        self.bev.show_frame(None)
        self.scene3d.show_frame(None, message=text)
        self.table.set_rows((), 0.0)
        self.findings.set_findings((), False)
        self.dropped.set_candidates(())
        self.decision.show_hint(text)

    def _flags_ready(self, flags: FrameFlags) -> None:
        self.navigator.set_flags(flags)
        if self.model.review is None or flags.frame_id != self.model.review.frame_id:
            self.navigator.set_review_state(flags.frame_id, flags.review)

    # -- selection and views ------------------------------------------------------------------

    def _show_selection(self, object_id: int | None) -> None:
        """Every panel on ``object_id``; the views re-rendered with it highlighted (asked for
        first: they are drawn on the workers while the panels here are filled; the side views
        and the decision panel, the slowest to fill, once the views are shown)."""
        frame = self.frame
        if frame is None:
            return
        self._render_views(with_scene=True)
        self.table.select(object_id, self.model.chosen)
        self.bev.set_selected(object_id)
        label = frame.label(object_id)
        self.box_form.show_box(None if label is None else label.box.array7[0], self.model.writable)
        self._details_due = True

    def _show_details(self) -> None:
        """The side views and the decision panel on the selection (while a drive plays, none:
        they say so, and show the frame it stops on)."""
        frame, self._details_due = self.frame, False
        if self.playback.playing:
            return
        label = None if frame is None else frame.label(self.model.selected)
        box = None if label is None else label.box.array7[0]
        if frame is not None:
            self.sides.show_box(box, frame.data.points_rect, self.model.writable)
        if label is not None:
            self.decision.show_sections(explain.explain_label(frame, label))
        else:
            self.decision.show_hint("Select an object to see why fusion made it.")

    def _render_views(self, with_scene: bool = False) -> None:
        """Ask for the camera and bird's-eye views (and, once they are shown, the 3D scene:
        the two views a frame switch waits for go first)."""
        model = self.model
        request = ViewRequest(
            model.frame,
            model.selected,
            model.layers,
            candidate=model.candidate,
        )
        self._generation = self.loader.render_views(request)
        self._views_due = {"camera", "bev"}
        self._scene_due = with_scene

    def _camera_rendered(self, generation: int, image) -> None:
        if generation == self._generation and self.frame is not None:
            self.camera.show_image(image)
            self._view_shown("camera")

    def _bev_rendered(self, generation: int, image) -> None:
        if generation == self._generation and self.frame is not None:
            self.bev.show_image(image)
            self._view_shown("bev")

    def _render_failed(self, message: str) -> None:
        self._scene_due = False
        if self._details_due:
            self._show_details()
        self.report_error(message)

    def _view_shown(self, view: str) -> None:
        self._views_due.discard(view)
        if self._views_due:
            return
        self.views_shown.emit(self.frame.frame_id)
        if self._details_due:
            self._show_details()
        if self._scene_due:
            self._scene_due = False
            self.scene3d.show_frame(self.frame, self.model.selected, self.model.layers)

    def _finding_chosen(self, finding: Finding) -> None:
        if finding.object_id is not None:
            self.model.select(finding.object_id)
        self.bev.center_on_metres(tuple(finding.box.location[0, [0, 2]]))
        self.decision.show_sections(explain.explain_finding(finding))

    def _candidate_chosen(self, candidate: Candidate) -> None:
        """A dropped candidate chosen: explained, and its input highlighted in the views."""
        if self.frame is not None:
            self.decision.show_sections(explain.explain_candidate(self.frame, candidate))
            self.model.choose_candidate(candidate.stream, candidate.index)

    def _step_object(self, delta: int) -> None:
        """The next (previous) object of the frame's review queue: closest decision first."""
        if self.frame is not None:
            self.model.select(step(self.frame.review_order, self.model.selected, delta))

    def _step_finding(self, delta: int) -> None:
        self.tabs.setCurrentWidget(self.findings)
        self.findings.step(delta)

    def _ask_frame(self) -> None:
        text, ok = QInputDialog.getText(self, "Go to frame", "Frame id:")
        if ok and text.strip():
            self.navigator.jump.setText(text)
            self.navigator.jump.returnPressed.emit()

    def _zoom_to_selected(self) -> None:
        box = self.model.box_of(self.model.selected)
        if box is None and self.model.selected_label is not None:  # view only: as fused
            box = self.model.selected_label.box.array7[0]
        if box is not None:
            self.camera.zoom_to(box)
            self.bev.zoom_to(box)
            self.scene3d.set_camera(zoom.orbit_on(self.scene3d.camera, box))

    def _whole_frame(self) -> None:
        self.camera.zoom_to(None)
        self.bev.fit()
        self.scene3d.reset_view()

    def _open_viewer(self) -> None:
        if self.frame is not None:
            open_viewer(self.frame, self.model.layers)

    # -- messages, shortcuts, closing -----------------------------------------------------------

    def report_error(self, message: str) -> None:
        """Show ``message`` (which names the file) in the message bar; the window goes on."""
        self.errors.append(message)
        self.message_bar.show_message(message)

    def show_shortcuts(self) -> None:
        dialog = QDialog(self)
        dialog.setWindowTitle("Keyboard shortcuts")
        browser = QTextBrowser()
        browser.setHtml(shortcut_sheet_html())
        layout = QVBoxLayout(dialog)
        layout.addWidget(browser)
        dialog.resize(620, 640)
        dialog.show()

    def is_settled(self) -> bool:
        """Nothing is loading or rendering, and the frame asked for (if any) is shown."""
        if self.loader.busy() or self.scene3d.busy() or self._scene_due:
            return False
        if self.frame is None:
            return True
        return self.camera.view.has_image() and self.bev.has_image() and self.scene3d.has_image()

    def _check_settled(self) -> None:
        if self.is_settled():
            self.settled.emit()

    def showEvent(self, event) -> None:
        super().showEvent(event)
        if self._splitters:  # the first show: the panels' starting shares, keys as commands
            for splitter, shares in self._splitters:
                horizontal = splitter.orientation() == Qt.Orientation.Horizontal
                total = splitter.width() if horizontal else splitter.height()
                splitter.setSizes([round(share * total) for share in shares])
            self.table.view.setFocus()
        self._splitters = []

    def closeEvent(self, event: QCloseEvent) -> None:
        """The review is saved and its lock given back; background work stops."""
        self._close_review()
        self.loader.shutdown()
        super().closeEvent(event)


def _freeze_startup_objects() -> None:
    """Once the first frame is shown: what the start made (modules, widgets) is kept out of the
    garbage collector's full passes, which then scan only what came since (a pause of about
    60 ms otherwise lands in a selection or a frame switch now and then)."""
    gc.collect()
    gc.freeze()


def legend_html() -> str:
    """One line of colour swatches: what each role's colour means in every view. It wraps
    between entries only, never inside a name."""
    swatches = [  # hyphens made non-breaking (U+2011): nowrap alone still breaks after them
        f"<span style='color:{_hex(colour)}'>&#9632;</span> {escape(role).replace('-', '&#8209;')}"
        for role, colour in ROLE_COLOURS.items()
    ]
    swatches.append("&#9476; LiDAR proposal (dashed, class colour)")
    return " &nbsp; ".join(f"<span style='white-space:nowrap'>{s}</span>" for s in swatches)


def _hex(bgr: tuple[int, int, int]) -> str:
    b, g, r = bgr
    return f"#{r:02x}{g:02x}{b:02x}"


def shortcut_sheet_html() -> str:
    """The Help → Keyboard shortcuts sheet, from :mod:`reviewer.commands`."""
    parts = [
        "<h3>Keyboard-only path through a frame</h3>",
        "<p>J next object · A accept · X reject (each then the next object) · 1–9 a class · "
        "U unmatch · F fit · H flip · Page Down next frame</p>",
    ]
    for title, keys in commands.shortcut_sections():
        rows = "".join(
            f"<tr><td><b>{escape(k)}</b></td><td>{escape(what)}</td></tr>" for k, what in keys
        )
        parts.append(f"<h4>{escape(title)}</h4><table cellspacing=4>{rows}</table>")
    return "".join(parts)
