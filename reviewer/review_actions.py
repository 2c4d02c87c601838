"""The window's corrections: each edit command of :mod:`reviewer.shortcuts` applied to the open
frame's review through :mod:`reviewer.session_bridge`, with the small dialogs some need (a
class, a camera detection, a LiDAR box); undo, redo, take-over, setting a bad file aside.

Nothing here decides what a correction does: the session does, and refuses what it cannot do
(the refusal is shown, nothing changes).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
from PySide6.QtCore import QObject, Signal
from PySide6.QtGui import QAction
from PySide6.QtWidgets import QComboBox, QDialog, QDialogButtonBox, QFormLayout, QInputDialog

from fusion_core.errors import FusionReviewError
from fusion_core.model import Candidate
from reviewer.frame_source import LoadedFrame
from reviewer.object_table import ANY
from reviewer.selection import Selection
from reviewer.session_bridge import ReviewBridge, label_filter, set_review_aside

#: commands that act on the selected label
ON_SELECTED = ("accept", "reject", "unmatch", "fit", "flip", "delete", "change_class")
#: commands that change the review
EDITS = (
    *ON_SELECTED,
    "match",
    "add_from_camera",
    "add_from_seed",
    "add_box",
    "accept_shown",
    "reject_shown",
    "finish",
)


class ReviewActions(QObject):
    """Corrections of the window's current review. ``window`` parents the dialogs; the other
    arguments say what is selected, chosen under Dropped, filtered in the table, and where the
    bird's-eye view is centred."""

    refused = Signal(str)  # why a command did nothing
    seed_wanted = Signal(bool)  # the bird's-eye view should take its next click as a seed

    def __init__(
        self,
        window,
        selection: Selection,
        chosen_candidate: Callable[[], Candidate | None],
        table_filter: Callable[[], tuple[str, str, str, float]],
        view_centre_m: Callable[[], tuple[float, float]],
    ):
        super().__init__(window)
        self._window = window
        self._selection = selection
        self._chosen_candidate = chosen_candidate
        self._table_filter = table_filter
        self._view_centre_m = view_centre_m
        self.review: ReviewBridge | None = None
        self.frame: LoadedFrame | None = None
        self.review_file: Path | None = None  # an unusable review file of the frame shown

    def handlers(self) -> dict[str, Callable[[], None]]:
        on_selected = {name: (lambda n=name: self._on_selected(n)) for name in ON_SELECTED}
        return {
            **on_selected,
            "match": self.match,
            "add_from_camera": self.add_from_camera,
            "add_from_seed": lambda: self.seed_wanted.emit(True),
            "add_box": self.add_box,
            "accept_shown": lambda: self._bulk("accept_where"),
            "reject_shown": lambda: self._bulk("reject_where"),
            "finish": lambda: self._do(lambda r: r.finish()),
            "undo": lambda: self._do(lambda r: r.undo()),
            "redo": lambda: self._do(lambda r: r.redo()),
            "save": lambda: self._do(lambda r: r.save()),
            "take_over": lambda: self._do(lambda r: r.take_over(), writable=False),
        }

    def update_actions(self, actions: dict[str, QAction]) -> None:
        """Enable what can be done now; undo and redo say what they would do."""
        review = self.review
        writable = review is not None and not review.read_only
        selected = self.frame is not None and self.frame.label(self._selection.object_id)
        for name in EDITS:
            actions[name].setEnabled(writable and (name not in ON_SELECTED or bool(selected)))
        actions["save"].setEnabled(writable)
        actions["take_over"].setEnabled(review is not None and review.holder is not None)
        actions["set_aside"].setEnabled(self.review_file is not None)
        for name in ("undo", "redo"):
            text = getattr(review, f"{name}_text")() if writable else None
            actions[name].setEnabled(text is not None)
            actions[name].setText(name.capitalize() + (f" {text}" if text else ""))

    # -- commands -------------------------------------------------------------------------

    def set_box(self, label_id: int, box7: np.ndarray) -> None:
        """The bird's-eye editor's gesture: the label's new box."""
        self._do(lambda r: r.set_box(label_id, box7))

    def add_from_seed(self, point_index: int | None) -> None:
        """A box grown from scan point ``point_index`` (None: the click hit no point)."""
        self.seed_wanted.emit(False)
        if point_index is None:
            self.refused.emit("no scan point there: click on a point of the object")
            return
        class_name = self._ask_class("Add a box grown from a point")
        if class_name is not None:
            self._do(lambda r: r.add_from_seed(class_name, point_index))

    def add_box(self) -> None:
        class_name = self._ask_class("Add a box by hand")
        if class_name is not None:
            x, z = self._view_centre_m()
            self._do(lambda r: r.add_box(class_name, r.hand_box(class_name, x, z)))

    def add_from_camera(self) -> None:
        candidate = self._chosen_candidate()
        if candidate is not None and candidate.stream == "camera":
            index = candidate.index
        else:
            index = self._ask_input("Add from camera object", "camera")
        if index is not None:
            self._do(lambda r: r.add_from_camera(index))

    def match(self) -> None:
        """Pair a camera object with a LiDAR box, both asked for (the selected label's own
        input first, and the one chosen under Dropped)."""
        label = self.frame.label(self._selection.object_id) if self.frame else None
        chosen = self._chosen_candidate()
        start = {"camera": None, "lidar": None}
        if label is not None and label.provenance is not None:
            start = {"camera": label.provenance.camera_index, "lidar": label.provenance.lidar_index}
        if chosen is not None:
            start[chosen.stream] = chosen.index
        pair = self._ask_pair(start)
        if pair is not None:
            self._do(lambda r: r.match(*pair))

    def set_aside(self) -> Path | None:
        """Rename the frame's unusable review file (its new path), so that it opens afresh."""
        if self.review_file is None:
            return None
        try:
            return set_review_aside(self.review_file)
        except OSError as error:
            self.refused.emit(f"{self.review_file}: cannot rename it ({error.strerror})")
            return None

    # -- helpers ----------------------------------------------------------------------------

    def _on_selected(self, name: str) -> None:
        label_id = self._selection.object_id
        if self.frame is None or self.frame.label(label_id) is None:
            self.refused.emit(f"{name.replace('_', ' ')}: select a label first")
            return
        if name == "change_class":
            class_name = self._ask_class(f"Class of label {label_id}")
            if class_name is not None:
                self._do(lambda r: r.change_class(label_id, class_name))
            return
        self._do(lambda r: getattr(r, name)(label_id))

    def _bulk(self, method: str) -> None:
        class_name, rule, state, min_score = self._table_filter()
        where = label_filter(
            *(None if value == ANY else value for value in (class_name, rule, state)), min_score
        )
        self._do(lambda r: getattr(r, method)(where))

    def _do(self, correction: Callable[[ReviewBridge], None], writable: bool = True) -> None:
        """Run ``correction`` on the review; a refusal is said, not raised."""
        if self.review is None:
            self.refused.emit("this frame has no review open (see the message above)")
            return
        if writable and self.review.read_only:
            self.refused.emit(f"read-only: {self.review.read_only_reason}")
            return
        try:
            correction(self.review)
        except FusionReviewError as error:
            self.refused.emit(str(error))

    def _ask_class(self, title: str) -> str | None:
        classes = list(self.review.classes) if self.review else []
        label = self.frame.label(self._selection.object_id) if self.frame else None
        current = classes.index(label.class_name) if label and label.class_name in classes else 0
        name, ok = QInputDialog.getItem(self._window, title, "Class:", classes, current, False)
        return name if ok else None

    def _inputs(self, stream: str) -> list[tuple[str, int]]:
        """(text, index) of the frame's camera detections or LiDAR boxes."""
        data = self.frame.data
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
        dialog = QDialog(self._window)
        dialog.setWindowTitle("Match a camera object with a LiDAR box")
        form = QFormLayout(dialog)
        boxes = {}
        for stream in ("camera", "lidar"):
            box = QComboBox()
            for text, index in self._inputs(stream):
                box.addItem(text, index)
            if start[stream] is not None:
                box.setCurrentIndex(max(box.findData(start[stream]), 0))
            form.addRow(f"{stream}:", box)
            boxes[stream] = box
        buttons = QDialogButtonBox(
            QDialogButtonBox.StandardButton.Ok | QDialogButtonBox.StandardButton.Cancel
        )
        buttons.accepted.connect(dialog.accept)
        buttons.rejected.connect(dialog.reject)
        form.addRow(buttons)
        if dialog.exec() != QDialog.DialogCode.Accepted:
            return None
        camera, lidar = boxes["camera"].currentData(), boxes["lidar"].currentData()
        if camera is None or lidar is None:
            self.refused.emit("match: the frame needs a camera object and a LiDAR box")
            return None
        return camera, lidar
