"""The paper's metrics: per class precision, recall, F1 and mean IoU of the matched pairs.

A frame's detections are matched to its ground truth one-to-one, greedily by score
(:func:`~fusion_core.evaluation.matching.greedy_match`), under a stated criterion. The KITTI
devkit's rules decide what counts (see :mod:`fusion_core.evaluation.rules`), at its most
inclusive level, hard:

* counted ground truth: objects of the class within the hard limits (2D height > 25 px,
  occlusion ≤ 2, truncation ≤ 0.5) and in the camera's field of view;
* ignored ground truth: the neighbour class (Van for Car, Person_sitting for Pedestrian) and
  objects of the class beyond the hard limits; a detection matched to one is neither a true nor a
  false positive, and an unmatched one is no false negative;
* a detection matched to nothing whose 2D box lies in a DontCare region (intersection over its
  area above 0.7 / 0.5 / 0.5) is not a false positive either;
* only objects in the camera's field of view take part: a 2D box (box2d) of positive area, or,
  for a box without one (−1 or NaN), a location in front of the camera (z > 0).

The mean IoU is the mean 3D IoU of the true-positive pairs, whatever the matching criterion.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from fusion_core.classes import class_is
from fusion_core.evaluation.matching import greedy_match
from fusion_core.evaluation.overlaps import FrameOverlaps
from fusion_core.evaluation.results import Counts, PaperMetrics
from fusion_core.evaluation.rules import EVALUATED_CLASSES, MIN_OVERLAP, neighbour_of, too_hard
from fusion_core.model import Boxes3D

HARD = 2


@dataclass(frozen=True, slots=True)
class Criterion:
    """When a detection may match a ground truth.

    ``kind`` "iou_3d": 3D IoU ≥ ``threshold[class]``; "center_distance": distance between the
    box centres in the bird's-eye (x, z) plane ≤ ``threshold[class]`` metres.
    """

    name: str
    description: str
    kind: str
    threshold: dict[str, float]


CRITERIA = (
    Criterion(
        "iou_strict",
        "3D IoU ≥ 0.7 / 0.5 / 0.5",
        "iou_3d",
        {"Car": 0.7, "Pedestrian": 0.5, "Cyclist": 0.5},
    ),
    Criterion(
        "iou_loose",
        "3D IoU ≥ 0.5 / 0.25 / 0.25",
        "iou_3d",
        {"Car": 0.5, "Pedestrian": 0.25, "Cyclist": 0.25},
    ),
    Criterion(
        "center_2m",
        "BEV centre distance ≤ 2 m",
        "center_distance",
        {"Car": 2.0, "Pedestrian": 2.0, "Cyclist": 2.0},
    ),
)


def paper_metrics(
    frames: Sequence[FrameOverlaps],
    criteria: Sequence[Criterion] = CRITERIA,
    classes: Sequence[str] = EVALUATED_CLASSES,
    min_score: float = 0.0,
) -> PaperMetrics:
    """The counts of each of ``classes`` under each of ``criteria``, summed over ``frames``.

    Detections scoring below ``min_score`` take no part.
    """
    totals = [[Counts() for _ in classes] for _ in criteria]
    for frame in frames:
        for column, class_name in enumerate(classes):
            for row, counts in enumerate(frame_counts(frame, class_name, criteria, min_score)):
                totals[row][column] += counts
    return PaperMetrics(
        criteria=tuple(c.name for c in criteria),
        classes=tuple(classes),
        counts=tuple(tuple(row) for row in totals),
        min_score=min_score,
    )


def frame_counts(
    frame: FrameOverlaps, class_name: str, criteria: Sequence[Criterion], min_score: float = 0.0
) -> list[Counts]:
    """One frame's counts for one class under each of ``criteria``."""
    gt_names = frame.gt.class_name
    is_class = class_is(gt_names, class_name)
    gt_rows = np.flatnonzero(
        in_camera_view(frame.gt) & (is_class | neighbour_of(gt_names, class_name))
    )
    det_rows = np.flatnonzero(
        in_camera_view(frame.det)
        & class_is(frame.det.class_name, class_name)
        & (frame.det.score >= min_score)
    )
    counted = (is_class & ~too_hard(frame.gt, HARD))[gt_rows]
    if len(det_rows) == 0:
        return [Counts(fn=int(counted.sum())) for _ in criteria]
    iou = frame.iou_3d[np.ix_(gt_rows, det_rows)].T  # (D, G)
    in_dontcare = frame.dontcare_fraction[det_rows] > MIN_OVERLAP[class_name]
    distance = np.linalg.norm(
        frame.det.location[det_rows][:, None, [0, 2]] - frame.gt.location[gt_rows][None, :, [0, 2]],
        axis=-1,
    )
    counts = []
    for criterion in criteria:
        if criterion.kind == "iou_3d":
            affinity, allowed = iou, iou >= criterion.threshold[class_name]
        else:
            affinity, allowed = -distance, distance <= criterion.threshold[class_name]
        match = greedy_match(affinity, allowed, frame.det.score[det_rows], counted)
        matched = match >= 0
        true_positive = np.zeros(len(match), bool)
        true_positive[matched] = counted[match[matched]]
        tp_rows = np.flatnonzero(true_positive)
        counts.append(
            Counts(
                tp=len(tp_rows),
                fp=int((~matched & ~in_dontcare).sum()),
                fn=int(counted.sum()) - len(tp_rows),
                iou_sum=float(iou[tp_rows, match[tp_rows]].sum()),
            )
        )
    return counts


def in_camera_view(boxes: Boxes3D) -> np.ndarray:
    """(N,) bool: boxes in the camera's field of view (see the module docstring)."""
    box2d = boxes.box2d
    known = np.isfinite(box2d).all(axis=1) & ~(box2d == -1).all(axis=1)
    positive = (box2d[:, 2] > box2d[:, 0]) & (box2d[:, 3] > box2d[:, 1])
    return np.where(known, positive, boxes.location[:, 2] > 0)
