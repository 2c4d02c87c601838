"""The window's corrections: each edit command of :mod:`reviewer.commands` run on the
:class:`~reviewer.model.ReviewerModel`, with the small dialogs some need (a class, a camera
detection, a LiDAR box); the bird's-eye editor's gestures and nudges; setting a bad review file
aside.

Nothing here decides what a correction does: the session does, and refuses what it cannot do
(the refusal is shown, nothing changes).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
from PySide6.QtCore import QObject, QTimer, Signal
from PySide6.QtGui import QAction
from PySide6.QtWidgets import (
    QComboBox,
    QDialog,
    QDialogButtonBox,
    QFormLayout,
    QInputDialog,
    QWidget,
)

from fusion_core.annotation.operations import (
    AcceptWhere,
    AddBox,
    AddFromCamera,
    AddFromSeed,
    Match,
    RejectWhere,
    SetBox,
    SetClass,
    geometry_fields,
)
from fusion_core.errors import FusionReviewError
from fusion_core.model import Candidate
from reviewer.commands import COMMANDS, Command
from reviewer.model import ReviewerModel
from reviewer.object_table import ANY
from reviewer.session_bridge import label_filter, set_review_aside

#: keyboard nudges with no pause longer than this are one undo step (a burst), milliseconds
NUDGE_BURST_MS = 1000


def set_box(label_id: int, box7: np.ndarray) -> SetBox:
    """The operation giving a label the (7,) rect box ``box7``."""
    return SetBox(label_id, **geometry_fields(box7))


def add_box(class_name: str, box7: np.ndarray) -> AddBox:
    """The operation adding a label of ``class_name`` with the (7,) rect box ``box7``."""
    return AddBox(class_name, **geometry_fields(box7))


def ask_form(parent: QWidget, title: str, rows: list[tuple[str, QWidget]], answer: Callable):
    """What ``answer()`` reads of the fields once the user confirms a dialog ``title`` of the
    (label, field) ``rows`` (None: cancelled)."""
    dialog = QDialog(parent)
    dialog.setWindowTitle(title)
    form = QFormLayout(dialog)
    for label, field in rows:
        form.addRow(label, field)
    buttons = QDialogButtonBox(
        QDialogButtonBox.StandardButton.Ok | QDialogButtonBox.StandardButton.Cancel
    )
    buttons.accepted.connect(dialog.accept)
    buttons.rejected.connect(dialog.reject)
    form.addRow(buttons)
    return answer() if dialog.exec() == QDialog.DialogCode.Accepted else None


class ReviewActions(QObject):
    """Corrections of the window's :class:`ReviewerModel`. ``window`` parents the dialogs; the
    other arguments say what is chosen under Dropped, filtered in the table, and where the
    bird's-eye view is centred."""

    refused = Signal(str)  # why a command did nothing
    seed_wanted = Signal(bool)  # the bird's-eye view should take its next click as a seed
    advanced = Signal()  # a command that moves on was applied: the next object, please

    def __init__(
        self,
        window,
        model: ReviewerModel,
        chosen_candidate: Callable[[], Candidate | None],
        table_filter: Callable[[], tuple[str, str, str, float]],
        view_centre_m: Callable[[], tuple[float, float]],
    ):
        super().__init__(window)
        self._window = window
        self.model = model
        self._chosen_candidate = chosen_candidate
        self._table_filter = table_filter
        self._view_centre_m = view_centre_m
        self._burst: int | None = None  # the label a burst of nudges is moving
        self._burst_end = QTimer(self, singleShot=True, interval=NUDGE_BURST_MS)
        self._burst_end.timeout.connect(self.end_burst)

    def handlers(self) -> dict[str, Callable[[], None]]:
        """What each command that acts on the review runs, by command id: its operation or
        its effect on the model, or the dialog that asks for what it needs."""
        run = {c.id: self._runner(c) for c in COMMANDS if c.operation or c.effect}
        return {
            **run,
            "change_class": self.change_class,
            "match": self.match,
            "add_from_camera": self.add_from_camera,
            "add_from_seed": lambda: self.seed_wanted.emit(True),
            "add_box": self.add_box,
            "accept_shown": lambda: self._bulk(AcceptWhere),
            "reject_shown": lambda: self._bulk(RejectWhere),
        }

    def update_actions(self, actions: dict[str, QAction]) -> None:
        """Enable what can be done now; undo and redo say what they would do."""
        for command in COMMANDS:
            actions[command.id].setEnabled(command.enabled(self.model))
            if command.text is not None:
                actions[command.id].setText(command.text(self.model))

    # -- commands -------------------------------------------------------------------------

    def set_box(self, label_id: int, box7: np.ndarray) -> None:
        """The bird's-eye editor's gesture: the label's new box."""
        self._do(lambda m: m.apply(set_box(label_id, box7)))

    def nudge(self, label_id: int, box7: np.ndarray) -> None:
        """A key press of the bird's-eye editor: the label's new box, applied now; the nudges
        of one burst are one undo step."""
        if self._burst != label_id:
            self.end_burst()
            self._do(lambda m: m.begin_group(f"nudge label {label_id}"), burst=True)
            self._burst = label_id
        self._burst_end.start()
        self._do(lambda m: m.apply(set_box(label_id, box7)), burst=True)

    def end_burst(self) -> None:
        """Close the undo step of the nudges so far (another command, a pause, a frame left)."""
        self._burst_end.stop()
        burst, self._burst = self._burst, None
        if burst is not None and self.model.writable:
            self._do(lambda m: m.end_group(), burst=True)

    def change_class(self) -> None:
        label = self.model.selected_label
        if label is None:
            self.refused.emit("change class: select a label first")
            return
        class_name = self._ask_class(f"Class of label {label.label_id}")
        if class_name is not None:
            self._do(lambda m: m.apply(SetClass(label.label_id, class_name)))

    def add_from_seed(self, point_index: int | None) -> None:
        """A box grown from scan point ``point_index`` (None: the click hit no point)."""
        self.seed_wanted.emit(False)
        if point_index is None:
            self.refused.emit("no scan point there: click on a point of the object")
            return
        class_name = self._ask_class("Add a box grown from a point")
        if class_name is not None:
            self._do(lambda m: m.apply(AddFromSeed(class_name, point_index)))

    def add_box(self) -> None:
        class_name = self._ask_class("Add a box by hand")
        if class_name is not None:
            x, z = self._view_centre_m()
            self._do(lambda m: m.apply(add_box(class_name, m.hand_box(class_name, x, z))))

    def add_from_camera(self) -> None:
        candidate = self._chosen_candidate()
        if candidate is not None and candidate.stream == "camera":
            index = candidate.index
        else:
            index = self._ask_input("Add from camera object", "camera")
        if index is not None:
            self._do(lambda m: m.apply(AddFromCamera(index)))

    def match(self) -> None:
        """Pair a camera object with a LiDAR box, both asked for (the selected label's own
        input first, and the one chosen under Dropped)."""
        label = self.model.selected_label
        chosen = self._chosen_candidate()
        start = {"camera": None, "lidar": None}
        if label is not None and label.provenance is not None:
            start = {"camera": label.provenance.camera_index, "lidar": label.provenance.lidar_index}
        if chosen is not None:
            start[chosen.stream] = chosen.index
        pair = self._ask_pair(start)
        if pair is not None:
            self._do(lambda m: m.apply(Match(*pair)))

    def set_aside(self) -> Path | None:
        """Rename the frame's unusable review file (its new path), so that it opens afresh."""
        review_file = self.model.review_file
        if review_file is None:
            return None
        try:
            return set_review_aside(review_file)
        except OSError as error:
            self.refused.emit(f"{review_file}: cannot rename it ({error.strerror})")
            return None

    # -- helpers ----------------------------------------------------------------------------

    def _runner(self, command: Command) -> Callable[[], None]:
        if command.operation is None:
            return lambda: self._do(command.effect)

        def change(model: ReviewerModel) -> None:
            made = command.operation(model)
            if isinstance(made, tuple):
                model.apply_all(
                    made, f"{command.label} labels {', '.join(map(str, model.targets))}"
                )
            else:
                model.apply(made)

        def run() -> None:
            if self._do(change) and command.advance:
                self.advanced.emit()

        return run

    def _bulk(self, kind: type[AcceptWhere] | type[RejectWhere]) -> None:
        class_name, rule, state, min_score = self._table_filter()
        where = label_filter(
            *(None if value == ANY else value for value in (class_name, rule, state)), min_score
        )
        self._do(lambda m: m.apply(kind(where)))

    def _do(self, change: Callable[[ReviewerModel], None], burst: bool = False) -> bool:
        """Make ``change`` to the model (``burst``: a nudge; anything else ends the nudges'
        undo step first); whether it was made (a refusal is said, not raised)."""
        if not burst:
            self.end_burst()
        try:
            change(self.model)
        except FusionReviewError as error:
            self.refused.emit(str(error))
            return False
        return True

    def _ask_class(self, title: str) -> str | None:
        classes = list(self.model.classes)
        label = self.model.selected_label
        current = classes.index(label.class_name) if label and label.class_name in classes else 0
        name, ok = QInputDialog.getItem(self._window, title, "Class:", classes, current, False)
        return name if ok else None

    def _inputs(self, stream: str) -> list[tuple[str, int]]:
        """(text, index) of the frame's camera detections or LiDAR boxes."""
        data = self.model.frame.data
        if stream == "camera":
            detections = data.detections
            rows = [] if detections is None else range(len(detections))
            return [(f"#{k} {detections.class_name[k]} {detections.score[k]:.2f}", k) for k in rows]
        boxes = data.proposals
        return [
            (
                f"#{k} {boxes.class_name[k]} {boxes.score[k]:.2f} at "
                f"{np.hypot(*boxes.location[k, [0, 2]]):.0f} m",
                k,
            )
            for k in range(len(boxes))
        ]

    def _ask_input(self, title: str, stream: str) -> int | None:
        entries = self._inputs(stream)
        if not entries:
            self.refused.emit(f"this frame has no {stream} input")
            return None
        texts = [text for text, _ in entries]
        text, ok = QInputDialog.getItem(self._window, title, f"{stream}:", texts, 0, False)
        return dict(entries)[text] if ok else None

    def _ask_pair(self, start: dict[str, int | None]) -> tuple[int, int] | None:
        boxes = {}
        for stream in ("camera", "lidar"):
            box = QComboBox()
            for text, index in self._inputs(stream):
                box.addItem(text, index)
            if start[stream] is not None:
                box.setCurrentIndex(max(box.findData(start[stream]), 0))
            boxes[stream] = box
        title = "Match a camera object with a LiDAR box"
        rows = [(f"{stream}:", box) for stream, box in boxes.items()]
        pair = ask_form(
            self._window, title, rows, lambda: [b.currentData() for b in boxes.values()]
        )
        if pair is None:
            return None
        camera, lidar = pair
        if camera is None or lidar is None:
            self.refused.emit("match: the frame needs a camera object and a LiDAR box")
            return None
        return camera, lidar
