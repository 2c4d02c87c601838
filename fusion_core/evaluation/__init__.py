"""Evaluation: the official KITTI AP (2D, BEV, 3D, AOS) and the paper's P / R / F1 / mIoU, and
the findings a reviewer looks at.

:func:`evaluate_folder` reads result and label files and returns an
:class:`~fusion_core.evaluation.results.Evaluation`, whose ``to_json()`` is the object
documented in docs/formats.md ("Evaluation JSON").
"""

from fusion_core.evaluation.evaluate import evaluate_folder, evaluate_frames, load_frame_overlaps
from fusion_core.evaluation.kitti_ap import kitti_ap
from fusion_core.evaluation.overlaps import FrameOverlaps, frame_overlaps
from fusion_core.evaluation.paper_metrics import CRITERIA, Criterion, paper_metrics
from fusion_core.evaluation.results import (
    AveragePrecision,
    ByDifficulty,
    ClassAP,
    Comparison,
    Counts,
    Evaluation,
    KittiAP,
    PaperMetrics,
)

__all__ = [
    "CRITERIA",
    "AveragePrecision",
    "ByDifficulty",
    "ClassAP",
    "Comparison",
    "Counts",
    "Criterion",
    "Evaluation",
    "FrameOverlaps",
    "KittiAP",
    "PaperMetrics",
    "evaluate_folder",
    "evaluate_frames",
    "frame_overlaps",
    "kitti_ap",
    "load_frame_overlaps",
    "paper_metrics",
]
