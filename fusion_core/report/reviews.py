"""A run's reviews as the report sees them: each frame's review state and its reviewed boxes,
and the index's review progress.

A frame without a review file stands unreviewed, its labels the fused objects as they are; its
reviewed boxes are then those fused objects, so the reviewed labels can be evaluated over every
frame. The boxes are what ``fusion-review export --format kitti`` writes for the frame
(:func:`~fusion_core.annotation.kitti_labels.complete_boxes` of the labels as they stand).
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from fusion_core.annotation import batch
from fusion_core.annotation.kitti_labels import complete_boxes
from fusion_core.annotation.labels import Label, ReviewState
from fusion_core.annotation.review import FrameState
from fusion_core.annotation.review_file import read_review
from fusion_core.annotation.session import labels_as_they_stand
from fusion_core.kitti import KittiDataset
from fusion_core.model import Boxes3D, Detections2D, Frame
from fusion_core.report.html import table
from fusion_core.runs import RunFolder


@dataclass(frozen=True, slots=True)
class FrameReviewSummary:
    """Where one frame stands in its review.

    ``labels``: (label id, class, review state) in display order, rejected ones included.
    ``operations`` / ``annotators``: journal entries counted by op name / by annotator.
    ``has_file``: whether the frame has a review file (else it stands unreviewed).
    """

    frame_state: FrameState
    labels: tuple[tuple[int, str, ReviewState], ...]
    operations: tuple[tuple[str, int], ...]
    annotators: tuple[tuple[str, int], ...]
    has_file: bool


def run_has_reviews(run: RunFolder, frame_ids: list[str]) -> bool:
    """Whether any of the run's frames has a review file (files set aside beside them, e.g.
    ``NNNNNN.corrupt-*.json``, are no frame's review)."""
    return any(batch.current(run.review_path(frame_id)).is_file() for frame_id in frame_ids)


def reviewed_labels(run: RunFolder, dataset: KittiDataset) -> dict[str, Boxes3D]:
    """The reviewed boxes (:func:`frame_review`) of each of the run's frames marked reviewed,
    by frame id in the run's order: what ``adapt`` takes as the truth."""
    labels = {}
    for frame_id in run.frame_ids():
        path = batch.current(run.review_path(frame_id))
        if path.is_file() and read_review(path).review.state is FrameState.REVIEWED:
            frame = dataset.frame(frame_id)
            labels[frame_id] = frame_review(run, frame, run.read_camera(frame), dataset.root)[1]
    return labels


def frame_review(
    run: RunFolder,
    frame: Frame,
    camera: Detections2D | None,
    dataset_root: Path,
) -> tuple[FrameReviewSummary, Boxes3D]:
    """The review state of ``frame`` in ``run`` and its reviewed boxes (complete KITTI boxes,
    rect frame; rejected labels left out).

    Raises :class:`~fusion_core.errors.ReviewFileError` for a corrupt review file and
    :class:`~fusion_core.errors.StaleReviewError` for one made from other inputs than the run
    folder holds now.
    """
    frame_id = frame.frame_id
    labels = labels_as_they_stand(run.root, frame_id, dataset_root)
    path = batch.current(run.review_path(frame_id))  # a committed batch's file, after a crash
    if path.is_file():
        stored = read_review(path)
        state = stored.review.state
        operations = Counter(entry.op for entry in stored.journal)
        annotators = Counter(entry.annotator for entry in stored.journal)
    else:
        state, operations, annotators = FrameState.UNREVIEWED, Counter(), Counter()
    summary = FrameReviewSummary(
        state,
        tuple(_label_row(label) for label in labels),
        tuple(sorted(operations.items())),
        tuple(sorted(annotators.items())),
        path.is_file(),
    )
    return summary, complete_boxes(labels, frame, camera)


def _label_row(label: Label) -> tuple[int, str, ReviewState]:
    return label.label_id, label.class_name, label.state


@dataclass
class ReviewProgress:
    """The review progress of a run, summed over its frames' :class:`FrameReviewSummary`."""

    frame_states: Counter = field(default_factory=Counter)
    label_states: Counter = field(default_factory=Counter)
    operations: Counter = field(default_factory=Counter)
    annotators: Counter = field(default_factory=Counter)
    reviewed_frames: int = 0  # frames with a review file

    def add(self, summary: FrameReviewSummary) -> None:
        self.frame_states[summary.frame_state] += 1
        self.label_states.update(state for _, _, state in summary.labels)
        self.operations.update(dict(summary.operations))
        self.annotators.update(dict(summary.annotators))
        self.reviewed_frames += summary.has_file


def review_progress_section(progress: ReviewProgress, frames: int) -> list[str]:
    """The index's review section: frames by state, labels by state, corrections, annotators;
    ``frames``: the run's frames in the report."""
    rest = ""
    if progress.reviewed_frames < frames:
        rest = "; the rest stand unreviewed, their labels the fused objects"
    return [
        "<h2>Review</h2>",
        f"<p>{progress.reviewed_frames} of {frames} frames have a review{rest}. Corrections are "
        "the review journals' entries, by operation.</p>",
        '<div class="tables">',
        table(["frame state", "frames"], sorted(progress.frame_states.items())),
        table(["label state", "labels"], sorted(progress.label_states.items())),
        table(["correction", "count"], progress.operations.most_common()),
        table(["annotator", "operations"], progress.annotators.most_common()),
        "</div>",
    ]
