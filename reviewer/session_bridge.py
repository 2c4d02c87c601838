"""The reviewer's one coupling to the review-session model (:mod:`fusion_core.annotation`).

Opening a frame's review (on a worker thread), the corrections the window's commands ask for,
undo and redo, the lock, and each frame's review state for the navigator. Every correction is
a session operation: the window holds none of their logic. Qt-free.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fusion_core.annotation import batch
from fusion_core.annotation.label_filter import LabelFilter
from fusion_core.annotation.labels import Label
from fusion_core.annotation.operations import (
    Accept,
    AcceptWhere,
    AddBox,
    AddFromCamera,
    AddFromSeed,
    Delete,
    Finish,
    FitToPoints,
    FlipHeading,
    Match,
    Operation,
    Reject,
    RejectWhere,
    SetBox,
    SetClass,
    Unmatch,
)
from fusion_core.annotation.review import FrameState
from fusion_core.annotation.review_file import read_review, review_path, set_aside
from fusion_core.annotation.session import ReviewEvent, ReviewSession
from fusion_core.errors import FusionReviewError, ReviewFileError
from fusion_core.model import Boxes3D, Candidate, Detections2D, Frame, FusionResult

#: the states a frame's review is in, as the navigator names them
UNREVIEWED, REVIEWED, UNREADABLE = (
    str(FrameState.UNREVIEWED),
    str(FrameState.REVIEWED),
    "unreadable",
)


@dataclass(frozen=True, slots=True)
class OpenedReview:
    """The outcome of opening a frame's review: the session, or why there is none (``problem``
    names the file; ``review_file`` is the review file that could not be used, if that was it)."""

    session: ReviewSession | None
    problem: str | None = None
    review_file: Path | None = None


def open_review(
    run_root: Path, frame_id: str, dataset_root: Path, annotator: str | None
) -> OpenedReview:
    """Open frame ``frame_id``'s review (read-only when another session holds it)."""
    try:
        session = ReviewSession.open(run_root, frame_id, annotator, dataset_root)
    except ReviewFileError as error:
        return OpenedReview(None, str(error), error.path)
    except FusionReviewError as error:
        return OpenedReview(None, str(error))
    return OpenedReview(session)


def set_review_aside(review_file: Path) -> Path:
    """Rename an unusable review file out of the way (nothing is deleted); its new path."""
    return set_aside(review_file, "set-aside")


def frame_review_state(run_root: Path, frame_id: str) -> str:
    """The state of a frame's review as its file says (``unreviewed`` without one,
    :data:`UNREADABLE` for a file that cannot be read)."""
    path = batch.current(review_path(run_root, frame_id))
    if not path.is_file():
        return UNREVIEWED
    try:
        return str(read_review(path).review.state)
    except ReviewFileError:
        return UNREADABLE


def label_filter(class_name: str | None, rule: str | None, state: str | None, min_score: float):
    """The session's filter of the labels a bulk accept or reject takes (None: any)."""
    return LabelFilter(
        classes=() if class_name is None else (class_name,),
        rules=() if rule is None else (rule,),
        states=() if state is None else (state,),
        min_score=min_score or None,
    )


class ReviewBridge:
    """The window's handle on one frame's :class:`ReviewSession`."""

    def __init__(self, session: ReviewSession):
        self.session = session

    # -- state ----------------------------------------------------------------------------

    @property
    def frame_id(self) -> str:
        return self.session.frame_id

    @property
    def labels(self) -> tuple[Label, ...]:
        return self.session.labels

    @property
    def dropped(self) -> tuple[Candidate, ...]:
        return self.session.dropped

    @property
    def state(self) -> str:
        return str(self.session.state)

    @property
    def read_only(self) -> bool:
        return self.session.read_only

    @property
    def read_only_reason(self) -> str | None:
        """Why this window may only read the frame's review, in words (None: it may edit it)."""
        return self.session.why_read_only

    @property
    def holder(self) -> str | None:
        """Who holds the frame when this window may only read it, in words."""
        holder = self.session.holder
        return None if holder is None else holder.describe()

    @property
    def path(self) -> Path:
        return self.session.path

    @property
    def classes(self) -> tuple[str, ...]:
        """The classes a label may have (those the run fuses)."""
        return tuple(self.session.inputs.config.decisions.classes)

    @property
    def ground_y_m(self) -> float:
        """Rect y of the ground under the camera (a hand-drawn box stands on it), metres."""
        return float(self.session.inputs.config.lifting.camera_height_m)

    def frame_inputs(self) -> tuple[Frame, Detections2D, FusionResult, Boxes3D]:
        """The frame and run outputs the session read: the frame, the camera detections, the
        fusion record, the LiDAR boxes."""
        inputs = self.session.inputs
        return inputs.frame, inputs.camera, inputs.result, inputs.lidar

    def hand_box(self, class_name: str, x_m: float, z_m: float) -> np.ndarray:
        """(7,) a box of the class's median size (its size prior) standing on the ground at
        rect (x, z), heading forward (+z): where a box drawn by hand starts."""
        h, w, length = self.session.inputs.fusion.priors[class_name].hwl_m
        return np.array([x_m, self.ground_y_m, z_m, h, w, length, -np.pi / 2])

    def undo_text(self) -> str | None:
        return self.session.undo_text if self.session.can_undo else None

    def redo_text(self) -> str | None:
        return self.session.redo_text if self.session.can_redo else None

    def prepare(self) -> None:
        """Compute what unmatch, match, fit and add will need (fusion's per-frame state), so
        that a worker thread does it rather than the first correction."""
        self.session.inputs.fusion  # noqa: B018 - a cached property, computed here

    def on_change(self, callback: Callable[[ReviewEvent], None]) -> None:
        self.session.changed.connect(callback)

    # -- corrections (each raises FusionReviewError, changing nothing, when refused) --------

    def accept(self, label_id: int) -> None:
        self._apply(Accept(label_id))

    def reject(self, label_id: int) -> None:
        self._apply(Reject(label_id))

    def unmatch(self, label_id: int) -> None:
        self._apply(Unmatch(label_id))

    def fit(self, label_id: int) -> None:
        self._apply(FitToPoints(label_id))

    def flip(self, label_id: int) -> None:
        self._apply(FlipHeading(label_id))

    def delete(self, label_id: int) -> None:
        self._apply(Delete(label_id))

    def change_class(self, label_id: int, class_name: str) -> None:
        self._apply(SetClass(label_id, class_name))

    def set_box(self, label_id: int, box7: np.ndarray) -> None:
        """The label's box as the bird's-eye editor asks: (7,) rect ``[x, y, z, h, w, l, ry]``."""
        box7 = np.asarray(box7, np.float64)
        self._apply(
            SetBox(
                label_id, tuple(map(float, box7[:3])), tuple(map(float, box7[3:6])), float(box7[6])
            )
        )

    def match(self, camera_index: int, lidar_index: int) -> None:
        self._apply(Match(camera_index, lidar_index))

    def add_from_camera(self, camera_index: int) -> None:
        self._apply(AddFromCamera(camera_index))

    def add_from_seed(self, class_name: str, point_index: int) -> None:
        self._apply(AddFromSeed(class_name, point_index))

    def add_box(self, class_name: str, box7: np.ndarray) -> None:
        box7 = np.asarray(box7, np.float64)
        self._apply(
            AddBox(
                class_name,
                tuple(map(float, box7[:3])),
                tuple(map(float, box7[3:6])),
                float(box7[6]),
            )
        )

    def accept_where(self, where: LabelFilter) -> None:
        self._apply(AcceptWhere(where))

    def reject_where(self, where: LabelFilter) -> None:
        self._apply(RejectWhere(where))

    def finish(self) -> None:
        self._apply(Finish())

    def undo(self) -> None:
        self.session.undo()

    def redo(self) -> None:
        self.session.redo()

    def take_over(self) -> None:
        self.session.take_over()

    def save(self) -> None:
        self.session.save()

    def close(self) -> None:
        """Save what is unsaved and give the lock back."""
        self.session.close()

    def _apply(self, operation: Operation) -> None:
        self.session.apply(operation)
