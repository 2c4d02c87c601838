"""The report's curves, from the evaluation's per-frame overlaps and its paper metrics.

Precision–recall: the paper metrics recomputed with detections scoring below each of a few
score thresholds left out. F1 against distance: the frames cut to the objects in each range
band (bird's-eye distance from the camera), labels and detections alike, then evaluated.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from fusion_core.errors import ConfigError
from fusion_core.evaluation import CRITERIA, Criterion, FrameOverlaps, paper_metrics
from fusion_core.evaluation.findings import bev_range_m
from fusion_core.evaluation.rules import EVALUATED_CLASSES

RANGE_BANDS_M = ((0.0, 10.0), (10.0, 20.0), (20.0, 30.0), (30.0, 40.0), (40.0, 50.0), (50.0, 80.0))


def criterion_named(name: str) -> Criterion:
    """The matching criterion called ``name``; :class:`ConfigError` listing them if none is."""
    for criterion in CRITERIA:
        if criterion.name == name:
            return criterion
    names = ", ".join(c.name for c in CRITERIA)
    raise ConfigError(f"matching criterion {name!r}: expected one of {names}")


@dataclass(frozen=True, slots=True)
class PrecisionRecall:
    """One class's precision and recall with the detections scoring below each of ``threshold``
    left out (parallel tuples, thresholds ascending)."""

    threshold: tuple[float, ...]
    precision: tuple[float, ...]
    recall: tuple[float, ...]


@dataclass(frozen=True, slots=True)
class F1ByRange:
    """One class's F1 in each range band (NaN where neither labels nor detections counted:
    nothing to score) and the counted labels in each (parallel to the bands)."""

    f1: tuple[float, ...]
    labels: tuple[int, ...]


def precision_recall(
    frames: Sequence[FrameOverlaps], criterion: Criterion, points: int = 15
) -> dict[str, PrecisionRecall]:
    """Each class's curve at up to ``points`` score thresholds (quantiles of all detection
    scores, so that each step drops a similar number of them); empty without detections."""
    scores = np.concatenate([f.det.score for f in frames]) if frames else np.zeros(0)
    if len(scores) == 0:
        return {}
    quantiles = np.unique(np.quantile(scores, np.linspace(0.0, 1.0, points)))
    thresholds = tuple(float(t) for t in quantiles)
    per_threshold = [paper_metrics(frames, [criterion], min_score=t) for t in thresholds]
    curves = {}
    for class_name in EVALUATED_CLASSES:
        counts = [metrics.of(criterion.name, class_name) for metrics in per_threshold]
        curves[class_name] = PrecisionRecall(
            thresholds, tuple(c.precision for c in counts), tuple(c.recall for c in counts)
        )
    return curves


def f1_by_range(
    frames: Sequence[FrameOverlaps],
    criterion: Criterion,
    bands: Sequence[tuple[float, float]] = RANGE_BANDS_M,
) -> dict[str, F1ByRange]:
    """Each class's F1 in each of ``bands``: the frames cut to the band (:func:`within_range`),
    then evaluated."""
    per_band = [
        paper_metrics([within_range(f, near, far) for f in frames], [criterion])
        for near, far in bands
    ]
    result = {}
    for class_name in EVALUATED_CLASSES:
        counts = [metrics.of(criterion.name, class_name) for metrics in per_band]
        result[class_name] = F1ByRange(
            f1=tuple(c.f1 if c.tp + c.fn + c.fp else float("nan") for c in counts),
            labels=tuple(c.tp + c.fn for c in counts),
        )
    return result


def within_range(frame: FrameOverlaps, near_m: float, far_m: float) -> FrameOverlaps:
    """The frame with only the labels and detections whose bird's-eye distance from the camera
    is in [near_m, far_m)."""

    def rows(boxes):
        distance = bev_range_m(boxes)
        return np.flatnonzero((distance >= near_m) & (distance < far_m))

    g, d = rows(frame.gt), rows(frame.det)
    return FrameOverlaps(
        frame_id=frame.frame_id,
        gt=frame.gt[g],
        det=frame.det[d],
        iou_2d=frame.iou_2d[np.ix_(g, d)],
        iou_bev=frame.iou_bev[np.ix_(g, d)],
        iou_3d=frame.iou_3d[np.ix_(g, d)],
        dontcare_fraction=frame.dontcare_fraction[d],
    )
