"""The report's curves, from the evaluation's per-frame overlaps and its paper metrics.

Precision–recall: the paper metrics recomputed with detections scoring below each of a few
score thresholds left out. F1 against distance: the frames cut to the objects in each range
band (bird's-eye distance from the camera), labels and detections alike, then evaluated.
"""

from __future__ import annotations

from collections.abc import Sequence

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


def precision_recall(
    frames: Sequence[FrameOverlaps], criterion: Criterion, points: int = 15
) -> dict[str, dict[str, list[float]]]:
    """``{class: {"threshold", "precision", "recall"}}``, at up to ``points`` score thresholds
    (quantiles of all detection scores, so that each step drops a similar number of them)."""
    scores = np.concatenate([f.det.score for f in frames]) if frames else np.zeros(0)
    if len(scores) == 0:
        return {}
    thresholds = np.unique(np.quantile(scores, np.linspace(0.0, 1.0, points)))
    curves = {c: {"threshold": [], "precision": [], "recall": []} for c in EVALUATED_CLASSES}
    for threshold in thresholds:
        metrics = paper_metrics(frames, [criterion], min_score=float(threshold))[criterion.name]
        for class_name, m in metrics.items():
            curves[class_name]["threshold"].append(float(threshold))
            curves[class_name]["precision"].append(m["precision"])
            curves[class_name]["recall"].append(m["recall"])
    return curves


def f1_by_range(
    frames: Sequence[FrameOverlaps],
    criterion: Criterion,
    bands: Sequence[tuple[float, float]] = RANGE_BANDS_M,
) -> dict[str, dict[str, list[float]]]:
    """``{class: {"f1": [per band], "labels": [counted labels per band]}}``; F1 is NaN in a band
    with neither labels nor detections counted (nothing to score)."""
    result = {c: {"f1": [], "labels": []} for c in EVALUATED_CLASSES}
    for near, far in bands:
        cut = [within_range(f, near, far) for f in frames]
        metrics = paper_metrics(cut, [criterion])[criterion.name]
        for class_name, m in metrics.items():
            counted = m["tp"] + m["fn"] + m["fp"]
            result[class_name]["f1"].append(m["f1"] if counted else float("nan"))
            result[class_name]["labels"].append(m["tp"] + m["fn"])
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
