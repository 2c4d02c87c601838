"""Reading reviews for the reviewer (:mod:`fusion_core.annotation`), Qt-free: opening a
frame's review (on a worker thread) and what it needs prepared, each frame's review state for
the navigator, the filter of a bulk correction, setting an unusable review file aside. The
corrections themselves are session operations the :class:`~reviewer.model.ReviewerModel`
applies."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from fusion_core.annotation import batch
from fusion_core.annotation.label_filter import LabelFilter
from fusion_core.annotation.labels import Label
from fusion_core.annotation.review import FrameReview, FrameState
from fusion_core.annotation.review_file import read_review, review_path, set_aside
from fusion_core.annotation.session import ReviewSession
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


def review_as_it_stands(
    run_root: Path, frame_id: str, result: FusionResult
) -> tuple[tuple[Label, ...], tuple[Candidate, ...]]:
    """A frame's labels and the inputs that are no label as its review file holds them, read
    without its lock (fusion's own, from ``result``, where it has none or one not readable)."""
    path = batch.current(review_path(run_root, frame_id))
    review = FrameReview.start(result)
    if path.is_file():
        try:
            review = read_review(path).review
        except ReviewFileError:
            pass  # opening the frame says what is wrong with it
    return review.labels, review.dropped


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


def frame_inputs(session: ReviewSession) -> tuple[Frame, Detections2D, FusionResult, Boxes3D]:
    """The frame and run outputs ``session`` read: the frame, the camera detections, the fusion
    record, the LiDAR boxes."""
    inputs = session.inputs
    return inputs.frame, inputs.camera, inputs.result, inputs.lidar


def prepare(session: ReviewSession) -> None:
    """Compute what unmatch, match, fit and add will need (fusion's per-frame state), so that a
    worker thread does it rather than the first correction."""
    session.inputs.fusion  # noqa: B018 - a cached property, computed here
