"""How well detection scores work as probabilities: reliability bins and expected calibration error.

A detection is *right* when its 3D IoU with a ground-truth object of its class reaches the loose
criterion (0.5 Car, 0.25 Pedestrian / Cyclist), as the LiDAR score calibration judges; a wrong
detection on a neighbour-class object (a Van for a Car) or inside a DontCare region is not
counted. Scores are read as probabilities clipped to [0, 1] (a raw score above 1 claims
certainty). The expected calibration error is the count-weighted mean gap between the mean score
and the fraction right over equal-width score bins.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from fusion_core.classes import class_is
from fusion_core.evaluation.overlaps import FrameOverlaps
from fusion_core.evaluation.paper_metrics import CRITERIA
from fusion_core.evaluation.rules import EVALUATED_CLASSES, NEIGHBOUR_CLASS

RIGHT_IOU = next(c for c in CRITERIA if c.name == "iou_loose").threshold
#: a wrong detection overlapping a neighbour-class object or a DontCare region this much is
#: not counted
IGNORE_OVERLAP = 0.5


@dataclass(frozen=True, slots=True)
class Reliability:
    """Scores against outcomes in ``bins`` equal-width bins of [0, 1] (parallel tuples; NaN mean
    and fraction in an empty bin) and the expected calibration error ``ece``, over ``count``
    detections."""

    mean_score: tuple[float, ...]
    fraction_right: tuple[float, ...]
    counts: tuple[int, ...]
    ece: float

    @property
    def count(self) -> int:
        return sum(self.counts)


def scored_outcomes(
    frames: Sequence[FrameOverlaps], classes: Sequence[str] = EVALUATED_CLASSES
) -> tuple[np.ndarray, np.ndarray]:
    """(scores, right) (N,) of the counted detections of ``classes`` over ``frames``."""
    scores, right = [np.zeros(0)], [np.zeros(0, bool)]
    for frame in frames:
        counted, is_right = judged(frame, classes)
        scores.append(frame.det.score[counted])
        right.append(is_right[counted])
    return np.concatenate(scores), np.concatenate(right)


def judged(
    frame: FrameOverlaps, classes: Sequence[str] = EVALUATED_CLASSES
) -> tuple[np.ndarray, np.ndarray]:
    """(counted, right) (D,) bool of each of ``frame``'s detections (one of another class is
    not counted)."""
    counted = np.zeros(len(frame.det), bool)
    right = np.zeros(len(frame.det), bool)
    for name in classes:
        rows = np.flatnonzero(class_is(frame.det.class_name, name))
        same = class_is(frame.gt.class_name, name)
        best = _best(frame.iou_3d[np.ix_(same, rows)])
        neighbour = NEIGHBOUR_CLASS.get(name)
        near = _best(
            frame.iou_3d[np.ix_(class_is(frame.gt.class_name, neighbour), rows)]
            if neighbour
            else np.zeros((0, len(rows)))
        )
        right[rows] = best >= RIGHT_IOU[name]
        ignored = (near >= IGNORE_OVERLAP) | (frame.dontcare_fraction[rows] >= IGNORE_OVERLAP)
        counted[rows] = right[rows] | ~ignored
    return counted, right


def reliability(scores: np.ndarray, right: np.ndarray, bins: int = 10) -> Reliability:
    """The :class:`Reliability` of (N,) ``scores`` (clipped to [0, 1]) against (N,) bool
    ``right``."""
    p = np.clip(np.asarray(scores, np.float64), 0.0, 1.0)
    right = np.asarray(right, bool)
    index = np.minimum((p * bins).astype(int), bins - 1)
    means, fractions, counts, gap = [], [], [], 0.0
    for k in range(bins):
        chosen = index == k
        n = int(chosen.sum())
        counts.append(n)
        if not n:
            means.append(float("nan"))
            fractions.append(float("nan"))
            continue
        mean, fraction = float(p[chosen].mean()), float(right[chosen].mean())
        means.append(mean)
        fractions.append(fraction)
        gap += n * abs(mean - fraction)
    ece = gap / len(p) if len(p) else float("nan")
    return Reliability(tuple(means), tuple(fractions), tuple(counts), ece)


def _best(overlaps: np.ndarray) -> np.ndarray:
    """(D,) the largest of each column of a (G, D) overlap matrix; 0 without rows."""
    return overlaps.max(axis=0) if overlaps.shape[0] else np.zeros(overlaps.shape[1])
