"""The labels of a frame under review: fused objects, or boxes an annotator made, with a state.

A review is a layer over a frame's fusion record (``frames/NNNNNN.json`` of a run folder): each
:class:`Label` starts as one fused object (same ``label_id`` as its ``object_id``) in state
``unreviewed``; corrections change a label's box, class or state, or add and remove labels.
Boxes are in the rect frame, as everywhere in ``fusion_core``.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from fusion_core.geometry import alpha_from_rotation_y
from fusion_core.model import Boxes3D, FusionResult, Provenance


class ReviewState(StrEnum):
    """Where a label stands in its review."""

    UNREVIEWED = "unreviewed"
    ACCEPTED = "accepted"  # the fused object is right as it is
    CORRECTED = "corrected"  # its box or class was changed by an annotator
    REJECTED = "rejected"  # a false positive: not exported
    ADDED = "added"  # made by an annotator (by hand, from a camera object or a cluster)


@dataclass(frozen=True, slots=True)
class Label:
    """One label of a frame.

    ``label_id``: unique within the frame's review, never reused (fused objects keep their
    ``object_id``; added labels count on from the largest id). ``box``: a length-1
    :class:`Boxes3D`, rect frame (its ``score`` is the fused score, 1.0 for a hand-made box).
    ``provenance``: why fusion made it, or how it was added (None for a box drawn by hand).
    ``track_id``: the track it belongs to in a sequence run (its fused object's, after the
    sequence pass; track operations set it), None outside a track.
    """

    label_id: int
    box: Boxes3D
    state: ReviewState
    provenance: Provenance | None
    track_id: int | None = None

    @property
    def class_name(self) -> str:
        return str(self.box.class_name[0])

    @property
    def exported(self) -> bool:
        """Whether the label belongs in the annotation files (every state but rejected)."""
        return self.state is not ReviewState.REJECTED


def labels_from_result(result: FusionResult) -> tuple[Label, ...]:
    """The starting labels of a review: one unreviewed label per fused object."""
    return tuple(
        Label(o.object_id, o.box, ReviewState.UNREVIEWED, o.provenance, o.track_id)
        for o in result.objects
    )


def exported_boxes(labels: tuple[Label, ...] | list[Label]) -> Boxes3D:
    """The boxes of the labels that are exported, in label order."""
    return Boxes3D.concatenate([label.box for label in labels if label.exported])


def annotated_box(class_name: str, box7: np.ndarray, score: float) -> Boxes3D:
    """The length-1 box of a label an annotator drew or reshaped, from its (7,) rect
    ``[x, y, z, h, w, l, ry]``: alpha follows from it; the 2D box is unknown (NaN: a 3D box's
    image box is its projection, made where one is needed, e.g. on export)."""
    box7 = np.asarray(box7, np.float64)
    return Boxes3D.create(
        [class_name],
        box7[:3],
        box7[3:6],
        box7[6:7],
        score=[score],
        alpha=alpha_from_rotation_y(box7[6:7], box7[None, :3]),
    )
