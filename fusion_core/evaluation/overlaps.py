"""One frame's ground truth and detections, paired with every overlap the evaluators need.

Computed once per frame (the costly part of an evaluation, so it is what runs in workers) and
shared by the KITTI AP and the paper's metrics.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fusion_core.classes import DONTCARE, class_in, class_is
from fusion_core.evaluation.rules import EVALUATED_CLASSES, NEIGHBOUR_CLASS, dontcare_fraction
from fusion_core.geometry import bev_iou, iou_2d, iou_3d
from fusion_core.model import Boxes3D


@dataclass(frozen=True, slots=True, eq=False)
class FrameOverlaps:
    """A frame's evaluated objects and their pairwise overlaps.

    ``gt``: the G ground-truth objects of the evaluated classes and their neighbour classes, in
    label-file order. ``det``: all D detections, in result-file order (the devkit lets a
    detection of another class that is too small for a difficulty take part as an ignored one).
    ``iou_2d``, ``iou_bev``, ``iou_3d``: (G, D) image-box IoU, bird's-eye IoU in rect (x, z) and
    3D IoU (boxes spanning y − h .. y). ``dontcare_fraction``: (D,) the largest fraction of each
    detection's 2D box inside a DontCare region.
    """

    frame_id: str
    gt: Boxes3D
    det: Boxes3D
    iou_2d: np.ndarray
    iou_bev: np.ndarray
    iou_3d: np.ndarray
    dontcare_fraction: np.ndarray

    def overlap(self, metric: str) -> np.ndarray:
        """(G, D) overlaps for ``metric`` "2d", "bev" or "3d"."""
        return {"2d": self.iou_2d, "bev": self.iou_bev, "3d": self.iou_3d}[metric]


def frame_overlaps(frame_id: str, labels: Boxes3D, detections: Boxes3D) -> FrameOverlaps:
    """Select a frame's evaluated ground truth and detections and compute their overlaps.

    ``labels``: the frame's label_2 boxes (DontCare rows included); ``detections``: its results.
    """
    gt_classes = [*EVALUATED_CLASSES, *NEIGHBOUR_CLASS.values()]
    gt = labels[class_in(labels.class_name, gt_classes)]
    det = detections
    regions = labels.box2d[class_is(labels.class_name, DONTCARE)]
    return FrameOverlaps(
        frame_id=frame_id,
        gt=gt,
        det=det,
        iou_2d=iou_2d(gt.box2d, det.box2d),
        iou_bev=bev_iou(gt.array7, det.array7),
        iou_3d=iou_3d(gt.array7, det.array7),
        dontcare_fraction=dontcare_fraction(det.box2d, regions),
    )
