"""The window's tracks: the timeline, the track panel and the trail kept on the model's frame,
selection and track, and the Track menu's operations run over every frame of the track (or on
the selected label: a box drawn joins a track, the previous selection's or one chosen nearby,
or starts one).

One selection through frames: selecting a label selects its track (:attr:`ReviewerModel.track`);
a frame shown selects the track's label there, where it has one. A track operation
(:mod:`fusion_core.annotation.tracks`) is applied to the frames' sessions and committed as one
batch (:func:`~fusion_core.annotation.script.apply_script`; the window's own session is saved
and closed first, so that the batch takes every frame's lock), then the frame is opened again
(or, where the operation left it alone, the frame it changed nearest it); Undo, when the
frame's last step is a track operation's part, undoes it in every frame as one
(:func:`~fusion_core.annotation.script.undo_track_operation`), and Redo redoes it so
(:func:`~fusion_core.annotation.script.redo_track_operation`).
"""

from __future__ import annotations

from collections.abc import Callable

from PySide6.QtCore import QObject, Signal
from PySide6.QtWidgets import QDoubleSpinBox, QInputDialog

from fusion_core.annotation.operations import TrackEdit
from fusion_core.annotation.script import (
    ScriptStep,
    apply_script,
    redo_track_operation,
    undo_track_operation,
)
from fusion_core.annotation.tracks import (
    TrackAdd,
    TrackAssign,
    TrackCopy,
    TrackDelete,
    TrackFitSize,
    TrackInterpolate,
    TrackMerge,
    TrackOperation,
    TrackPropagate,
    TrackSetClass,
    TrackSetSize,
    TrackSplit,
)
from fusion_core.errors import FusionReviewError, OperationError
from fusion_core.runs.sequence_tracks import read_tracks
from fusion_core.tracking import world_from_rect
from fusion_core.tracking.world import tracking_from_rect
from reviewer.box_form import FIELDS
from reviewer.commands import TRACK_OPERATION_ID
from reviewer.frame_source import LoadedFrame
from reviewer.model import FRAME, REVIEW, SELECTION, TRACK, ModelEvent, ReviewerModel
from reviewer.review_actions import ask_form
from reviewer.timeline import TimelineStrip, TrackPanel, TrailItem
from reviewer.track_choices import JOIN_REACH_FRAMES, TrackChoice, TrackStates
from reviewer.track_view import (
    RunLabels,
    TrackRow,
    TrackTimeline,
    same_labels,
    trail_footprints,
)


class TrackActions(QObject):
    """The tracks of the run ``window`` shows (see the module docstring)."""

    refused = Signal(str)  # why a track command did nothing

    def __init__(self, window, model: ReviewerModel, bev):
        super().__init__(window)
        self._window, self.model = window, model
        self.strip, self.panel = TimelineStrip(), TrackPanel()
        self.trail = TrailItem(bev)
        bev.scene().addItem(self.trail)
        self.timeline = TrackTimeline((), ())
        self._labels: dict[str, tuple] = {}
        self._poses = None  # (T, 4, 4) rect → tracking frame of each frame, once read
        self._tracks = None  # the run's tracks.json (None: not a sequence run, or unread)
        self._run_labels: RunLabels | None = None
        self._reselect: tuple[str, int] | None = None  # (frame id, label id) to select again
        self.strip.cell_chosen.connect(self.go_to)
        self.strip.frame_chosen.connect(lambda frame_id: self.go_to(frame_id, self.model.track))
        model.changed.connect(self._model_changed)
        window.loader.selection_of = self.label_in  # the frames prepared: with their label

    def handlers(
        self, undo: Callable[[], None], redo: Callable[[], None]
    ) -> dict[str, Callable[[], None]]:
        """The Track menu's commands, and Undo and Redo (``undo``, ``redo``: the frame's own)."""
        return {
            "track_set_class": self.set_class,
            "track_set_size": self.set_size,
            "track_fit_size": lambda: self.run(lambda r, f: TrackFitSize(r.track_id)),
            "track_new": lambda: self.run_on_label(lambda f, label_id: TrackAssign(f, label_id)),
            "track_join_previous": lambda: self.join(self.model.previous_track),
            "track_join": self.join,
            "track_extend": lambda: self.run(_extension),
            "track_fill_gaps": lambda: self.run(_gaps_filled),
            "track_merge": self.merge,
            "track_delete": lambda: self.run(lambda row, f: TrackDelete(row.track_id)),
            "track_delete_up_to": lambda: self.run(lambda r, f: TrackDelete(r.track_id, end=f)),
            "track_delete_on": lambda: self.run(lambda r, f: TrackDelete(r.track_id, start=f)),
            "track_split": lambda: self.run(lambda row, f: TrackSplit(row.track_id, f)),
            "track_interpolate": lambda: self.run(self._interpolation),
            "track_interpolate_keyframes": lambda: self.run(
                lambda row, f: TrackInterpolate(row.track_id, row.keyframe_before(f), f)
            ),
            "track_copy_next": lambda: self.run(lambda r, f: TrackCopy(r.track_id, f, 1), 1),
            "track_copy_previous": lambda: self.run(lambda r, f: TrackCopy(r.track_id, f, -1), -1),
            "track_propagate": lambda: self.run(lambda r, f: TrackPropagate(r.track_id, f)),
            "undo": lambda: self.undo(undo),
            "redo": lambda: self.redo(redo),
        }

    # -- what it shows --------------------------------------------------------------------

    def refresh(self) -> None:
        """The timeline again from every frame's labels as they stand (the frame shown: its
        open review's), where they changed."""
        source = self._window.source
        if source is None:
            return
        if self._run_labels is None:  # the first: is it a sequence run?
            self._run_labels = RunLabels(source.run)
            try:
                self._tracks = read_tracks(source.run)
            except FusionReviewError as error:
                self.refused.emit(str(error))
        if self._tracks is None:  # no tracks to show
            self.strip.hide()
            self.panel.hide()
            return
        frame_ids = source.frame_ids
        labels = self._run_labels.read(frame_ids)
        if self.model.review is not None:
            labels[self.model.review.frame_id] = self.model.review.labels
        unchanged = same_labels(self._labels, labels)  # a frame shown, nothing corrected
        self._labels = labels
        if unchanged:
            return
        self.timeline = TrackTimeline.of(frame_ids, labels, self._tracks)
        self.strip.show_timeline(self.timeline)
        self.strip.setVisible(bool(self.timeline.rows))
        self.panel.setVisible(bool(self.timeline.rows))

    def _model_changed(self, event: ModelEvent) -> None:
        model = self.model
        corrected = event.kind == REVIEW and event.review is not None
        if event.kind == FRAME or corrected:
            self.refresh()
        if model.frame is None:
            if event.kind == FRAME:
                self._show_track()  # none
            return
        frame_id = model.frame.frame_id
        if event.kind == FRAME and self._reselect is not None:
            (changed, label_id), self._reselect = self._reselect, None
            label = model.frame.label(label_id)
            if changed == frame_id and label is not None and label.exported:
                model.select(label_id)  # the frame a batch changed: its object kept (one it
                # rejected is not: the rest of its track stays selected)
        if event.kind in (FRAME, SELECTION) and model.selected is not None:
            model.select_track(self.timeline.track_of(frame_id, model.selected))
        elif event.kind == FRAME and model.track is not None:
            row = self._row()
            if row is None:  # no label holds it any more (deleted)
                model.select_track(None)
            else:
                model.select(row.labels.get(frame_id))
        if event.kind in (FRAME, SELECTION, TRACK) or corrected:
            self._show_track()
        if event.kind == TRACK:
            self._window.loader.selection_changed()  # the frames prepared: with its label

    def label_in(self, frame: LoadedFrame) -> int | None:
        """The selected track's label in ``frame`` (None: no track selected, or none there;
        the timeline may be older than ``frame``: a label since rejected is none)."""
        row = self._row()
        label = frame.label(None if row is None else row.labels.get(frame.frame_id))
        return label.label_id if label is not None and label.exported else None

    def _row(self) -> TrackRow | None:
        return self.timeline.row(self.model.track)

    def _show_track(self) -> None:
        frame = self.model.frame
        row = self._row()
        self.strip.set_current(None if frame is None else frame.frame_id, self.model.track)
        self.panel.show_track(None if row is None else row.describe())
        self.trail.show_trail(
            [] if row is None or frame is None else self._trail(row, frame.frame_id)
        )

    def _trail(self, row: TrackRow, frame_id: str):
        poses = self._tracking_poses()
        if poses is None:
            return []
        boxes = row.boxes(self._labels)
        return trail_footprints(self.timeline, row.track_id, frame_id, boxes, poses)

    def _tracking_poses(self):
        """(T, 4, 4) each frame's rect → the tracking frame (None: the run's poses are
        unreadable)."""
        if self._poses is None:
            source = self._window.source
            try:
                self._poses = tracking_from_rect(world_from_rect(source.dataset, source.frame_ids))
            except FusionReviewError:
                return None
        return self._poses

    def _states(self) -> TrackStates:
        poses = self._tracking_poses()
        if poses is None:
            raise OperationError("the run's ego poses cannot be read: no distances between tracks")
        return TrackStates(self.timeline, self._labels, poses)

    # -- going about ----------------------------------------------------------------------

    def go_to(self, frame_id: str, track_id: int | None) -> None:
        """Show frame ``frame_id`` with track ``track_id`` selected (its label there, if any)."""
        self.model.select_track(track_id)
        frame = self.model.frame
        if frame is not None and frame.frame_id == frame_id:
            row = self._row()
            self.model.select(None if row is None else row.labels.get(frame_id))
        else:
            self._window.open_frame(frame_id)

    # -- track operations -----------------------------------------------------------------

    def set_class(self, class_name: str | None = None) -> None:
        """Every frame's label of the selected track becomes ``class_name`` (None: asked)."""
        row = self._row()
        if row is None:
            return
        if class_name is None:
            classes = list(self.model.classes)
            current = classes.index(row.classes[0]) if row.classes[0] in classes else 0
            class_name, ok = QInputDialog.getItem(
                self._window,
                "Track class",
                f"Class of track {row.track_id}:",
                classes,
                current,
                False,
            )
            if not ok:
                return
        self.run(lambda r, f: TrackSetClass(r.track_id, class_name))

    def set_size(self, size: tuple[float, float, float] | None = None) -> None:
        """Every frame's box of the selected track gets ``size`` (l, w, h metres; None: asked,
        starting from the size of its box shown, else its median)."""
        row = self._row()
        if row is None:
            return
        if size is None:
            label = self.model.selected_label
            start = row.size_lwh_m
            if label is not None and row.labels.get(self.model.frame.frame_id) == label.label_id:
                h, w, length = label.box.array7[0][3:6]
                start = (float(length), float(w), float(h))
            size = _ask_size(self._window, row.track_id, start)
            if size is None:
                return
        self.run(lambda r, f: TrackSetSize(r.track_id, size))

    def join(self, track_id: int | None = None) -> None:
        """The selected label joins track ``track_id`` (None: chosen among the tracks of the
        neighbouring frames, nearest first)."""
        if track_id is None:
            choice = self._choose(self._join_choices, "Join a track", "The selected box joins:")
            if choice is None:
                return
            track_id = choice.track_id
        self.run_on_label(lambda f, label_id: TrackAssign(f, label_id, track_id))

    def _join_choices(self) -> list[TrackChoice]:
        label, frame_id = self.model.selected_label, self.model.frame.frame_id
        if label is None:
            raise OperationError("select a label first")
        choices = self._states().join_choices(frame_id, label.box.array7[0])
        if not choices:
            raise OperationError(
                f"no other track has a box within {JOIN_REACH_FRAMES} frames of frame {frame_id}"
            )
        return choices

    def merge(self, into: int | None = None) -> None:
        """The selected track's labels join track ``into`` (None: chosen among the tracks that
        share no frame with it, nearest first)."""
        if into is None:
            choice = self._choose(
                self._merge_choices, "Merge into a track", "The selected track joins:"
            )
            if choice is None:
                return
            into = choice.track_id
        self.run(lambda r, f: TrackMerge(r.track_id, into))

    def _merge_choices(self) -> list[TrackChoice]:
        if self.model.track is None:
            raise OperationError("select an object of a track first")
        choices = self._states().merge_choices(self.model.track)
        if not choices:
            raise OperationError(f"every other track shares a frame with track {self.model.track}")
        return choices

    def _choose(
        self, choices: Callable[[], list[TrackChoice]], title: str, prompt: str
    ) -> TrackChoice | None:
        """The track the user picks of ``choices`` (None: cancelled, or none to pick: said)."""
        try:
            offered = choices()
        except OperationError as error:
            self.refused.emit(str(error))
            return None
        items = [c.describe() for c in offered]
        item, ok = QInputDialog.getItem(self._window, title, prompt, items, 0, False)
        return offered[items.index(item)] if ok else None

    def _interpolation(self, row: TrackRow, frame_id: str) -> TrackOperation:
        ends = row.gap_around(frame_id, self.timeline.frame_ids)
        if ends is None:
            raise OperationError(f"frame {frame_id} lies in no gap of track {row.track_id}")
        return TrackInterpolate(row.track_id, *ends)

    def run(self, make: Callable[[TrackRow, str], TrackOperation], then: int = 0) -> None:
        """Apply the operation ``make`` makes of the selected track and the frame shown over
        every frame it touches, as one batch; then show the frame ``then`` frames on."""
        row, frame = self._row(), self.model.frame
        if row is None or frame is None:
            self.refused.emit("select an object of a track first")
            return
        self._apply(lambda: make(row, frame.frame_id), then)

    def run_on_label(self, make: Callable[[str, int], TrackOperation]) -> None:
        """Apply the operation ``make`` makes of the frame shown and its selected label, as
        :meth:`run` does."""
        frame, label = self.model.frame, self.model.selected_label
        if frame is None or label is None:
            self.refused.emit("select a label first")
            return
        self._apply(lambda: make(frame.frame_id, label.label_id))

    def _apply(self, make: Callable[[], TrackOperation], then: int = 0) -> None:
        """Apply the operation ``make`` makes (its refusal said) as one batch; then show the
        frame ``then`` frames on."""
        try:
            operation = make()
        except OperationError as error:
            self.refused.emit(str(error))
            return
        source = self._window.source
        frame_ids = source.frame_ids
        index = frame_ids.index(self.model.frame.frame_id) + then
        shown = frame_ids[index] if 0 <= index < len(frame_ids) else self.model.frame.frame_id

        def apply() -> list[str]:
            step = ScriptStep(0, None, operation)
            return list(
                apply_script(
                    source.results,
                    [step],
                    self._annotator(),
                    source.dataset.root,
                    "track operation",
                )
            )

        self._batch(apply, shown)

    def undo(self, frame_undo: Callable[[], None]) -> None:
        """Undo the frame's last step: a track operation's part is undone in every frame it
        touched (one step), anything else by ``frame_undo``."""
        self._step(self.model.undo_text(), frame_undo, undo_track_operation)

    def redo(self, frame_redo: Callable[[], None]) -> None:
        """Redo the frame's step undone: a track operation's part is redone in every frame it
        touched (one step; refused when one of them changed since), anything else by
        ``frame_redo``."""
        self._step(self.model.redo_text(), frame_redo, redo_track_operation)

    def _step(self, text: str | None, frame_step: Callable[[], None], track_step) -> None:
        """Undo or redo the step ``text`` names: ``track_step`` (the library's undo or redo of a
        track operation) when it is a track operation's part, else ``frame_step``."""
        op_id = self._track_operation(text)
        if op_id is None:
            frame_step()
            return
        source = self._window.source
        self._batch(
            lambda: track_step(source.results, op_id, self._annotator(), source.dataset.root),
            self.model.frame.frame_id,
        )

    def _track_operation(self, text: str | None) -> str | None:
        """The op id of the track operation whose part an undo or redo step ``text`` names
        (None: none)."""
        found = None if text is None else TRACK_OPERATION_ID.search(text)
        if found is None:
            return None
        op_id = found.group(1)
        journal = self.model.review.journal
        if any(e.op == TrackEdit.name and e.args.get("op_id") == op_id for e in journal):
            return op_id
        return None

    def _batch(self, change: Callable[[], list[str]], frame_id: str) -> None:
        """Close the window's review, make ``change`` to the run's reviews (it returns the
        frames it changed), show ``frame_id``, or the changed frame nearest it when it is not
        one (so that Undo there takes the change back); the frame shown: with its object
        selected again, in the track it now holds."""
        if self.model.selected is not None:
            self._reselect = (self.model.frame.frame_id, self.model.selected)
        refusal = None
        try:
            self.model.close_review()
            changed = change()
            if changed and frame_id not in changed:
                frame_id = min(changed, key=lambda f: (abs(int(f) - int(frame_id)), f))
        except FusionReviewError as error:  # the operation's own refusal, not the script's
            refused = error.__cause__ if isinstance(error.__cause__, OperationError) else error
            refusal = str(refused)
        self._window.open_frame(frame_id)
        if refusal is not None:  # said once the frame is opened (which clears what was said)
            self.refused.emit(refusal)

    def _annotator(self) -> str | None:
        return self._window.loader.annotator


def _gaps_filled(row: TrackRow, _frame_id: str) -> TrackAdd:
    """A box in every frame of the track's span that misses one."""
    if not row.gaps:
        raise OperationError(f"track {row.track_id} has no gap to fill")
    return TrackAdd(row.frames[0], row.frames[-1], track_id=row.track_id)


def _extension(row: TrackRow, frame_id: str) -> TrackAdd:
    """The track's boxes from its last frame before ``frame_id`` (none: ``frame_id`` lies before
    it, its first) to ``frame_id``, in the frames that miss one."""
    if frame_id in row.labels:
        raise OperationError(f"track {row.track_id} holds frame {frame_id} already")
    before = [f for f in row.frames if int(f) < int(frame_id)]
    ends = (before[-1], frame_id) if before else (frame_id, row.frames[0])
    return TrackAdd(*ends, track_id=row.track_id)


def _ask_size(parent, track_id: int, start: tuple[float, float, float]):
    """The size (l, w, h metres) the user gives track ``track_id``, starting from ``start``
    (None: cancelled); each within the box form's range of it."""
    ranges = {name: (low, high) for name, _tip, low, high in FIELDS}
    rows = []
    for name, key, value in zip(("Length", "Width", "Height"), "lwh", start, strict=True):
        field = QDoubleSpinBox()
        field.setRange(*ranges[key])
        field.setDecimals(2)
        field.setSingleStep(0.05)
        field.setSuffix(" m")
        field.setValue(value)
        rows.append((name, field))
    title = f"Size of track {track_id}"
    return ask_form(parent, title, rows, lambda: tuple(field.value() for _name, field in rows))
