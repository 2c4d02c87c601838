"""A frame's review as it stands: an immutable value that every correction replaces whole.

Corrections are pure functions from one :class:`FrameReview` to the next; labels they do not
touch are shared between the two, so keeping every state of a session (its undo history) costs
a tuple of references per step.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from enum import StrEnum

from fusion_core.annotation.labels import Label, labels_from_result
from fusion_core.errors import OperationError
from fusion_core.model import Candidate, FusionResult


class FrameState(StrEnum):
    """Where a frame stands in its review."""

    UNREVIEWED = "unreviewed"  # no correction yet
    IN_PROGRESS = "in-progress"  # corrected at least once since it was last marked reviewed
    REVIEWED = "reviewed"  # the annotator marked it done, every label decided


@dataclass(frozen=True, slots=True)
class FrameReview:
    """The labels of one frame under review, in display order, and what is no label.

    ``dropped``: the inputs that are no label and why (the fusion record's dropped candidates,
    then those the review's own re-decisions dropped, e.g. the halves of an unmatched pair that
    fusion's rules do not keep); an input that becomes a label again leaves it.
    ``next_label_id``: the id the next added label gets (ids are never reused).
    """

    frame_id: str
    labels: tuple[Label, ...]
    dropped: tuple[Candidate, ...]
    state: FrameState
    next_label_id: int

    @classmethod
    def start(cls, result: FusionResult) -> FrameReview:
        """The review before any correction: one unreviewed label per fused object."""
        labels = labels_from_result(result)
        next_id = max((label.label_id for label in labels), default=-1) + 1
        return cls(result.frame_id, labels, result.dropped, FrameState.UNREVIEWED, next_id)

    def label(self, label_id: int) -> Label:
        """The label with this id; :class:`OperationError` when there is none."""
        for label in self.labels:
            if label.label_id == label_id:
                return label
        ids = ", ".join(str(label.label_id) for label in self.labels) or "none"
        raise OperationError(f"frame {self.frame_id}: no label {label_id} (labels: {ids})")

    def with_labels(self, *labels: Label) -> FrameReview:
        """Labels replaced (same id) or appended (new id, taking the next id on from it)."""
        kept, ids, added = list(self.labels), [label.label_id for label in self.labels], []
        for label in labels:
            if label.label_id in ids:
                kept[ids.index(label.label_id)] = label
            else:
                added.append(label)
        next_id = max([self.next_label_id, *(label.label_id + 1 for label in added)])
        return FrameReview(self.frame_id, (*kept, *added), self.dropped, self.state, next_id)

    def without(self, *label_ids: int) -> FrameReview:
        """The labels with these ids removed."""
        gone = set(label_ids)
        return replace(self, labels=tuple(lb for lb in self.labels if lb.label_id not in gone))

    def changed_ids(self, other: FrameReview) -> frozenset[int]:
        """Ids of the labels that differ between this review and ``other``: replaced, added or
        removed (an untouched label is the same object in both)."""
        mine = {label.label_id: label for label in self.labels}
        theirs = {label.label_id: label for label in other.labels}
        return frozenset(i for i in mine.keys() | theirs.keys() if mine.get(i) is not theirs.get(i))
