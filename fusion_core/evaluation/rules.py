"""The KITTI devkit's evaluation rules, shared by the official AP and the paper's metrics.

Facts of the object devkit (``evaluate_object.cpp``, and its widely used python port):

* classes Car / Pedestrian / Cyclist with minimum overlaps 0.7 / 0.5 / 0.5 (2D, BEV and 3D);
* neighbour classes whose detections are neither true nor false positives: Van for Car,
  Person_sitting for Pedestrian;
* difficulties easy / moderate / hard: a ground-truth object counts only when its 2D box is
  taller than 40 / 25 / 25 px, it is occluded at most 0 / 1 / 2 and truncated at most
  0.15 / 0.3 / 0.5; otherwise it is ignored (a detection matched to it is not counted);
* DontCare regions: an unmatched detection whose 2D box lies inside one (intersection over the
  detection's area above the class's overlap) is not a false positive.
"""

from __future__ import annotations

import numpy as np

from fusion_core.classes import class_is
from fusion_core.model import KITTI_CLASSES, Boxes3D

DIFFICULTIES = ("easy", "moderate", "hard")
MIN_HEIGHT_PX = (40.0, 25.0, 25.0)
MAX_OCCLUSION = (0, 1, 2)
MAX_TRUNCATION = (0.15, 0.3, 0.5)
MIN_OVERLAP = {"Car": 0.7, "Pedestrian": 0.5, "Cyclist": 0.5}
NEIGHBOUR_CLASS = {"Car": "Van", "Pedestrian": "Person_sitting"}
EVALUATED_CLASSES = KITTI_CLASSES


def neighbour_of(names: np.ndarray, class_name: str) -> np.ndarray:
    """(N,) bool: names of ``class_name``'s ignored neighbour class (all False if it has none)."""
    neighbour = NEIGHBOUR_CLASS.get(class_name)
    if neighbour is None:
        return np.zeros(len(names), bool)
    return class_is(names, neighbour)


def box_height_px(box2d: np.ndarray) -> np.ndarray:
    """(N,) height y2 − y1 of (N, 4) image boxes, pixels."""
    return box2d[:, 3] - box2d[:, 1]


def too_hard(labels: Boxes3D, difficulty: int) -> np.ndarray:
    """(N,) bool: ground truth beyond the limits of ``difficulty`` (0 easy, 1 moderate, 2 hard).

    As the devkit: occluded above, truncated above, or 2D height at most the limit.
    """
    return (
        (labels.occluded > MAX_OCCLUSION[difficulty])
        | (labels.truncated > MAX_TRUNCATION[difficulty])
        | (box_height_px(labels.box2d) <= MIN_HEIGHT_PX[difficulty])
    )


def dontcare_fraction(boxes: np.ndarray, regions: np.ndarray) -> np.ndarray:
    """(N,) the largest fraction of each (N, 4) image box's area inside one of (M, 4) regions.

    Intersection over the box's own area (the devkit's criterion for DontCare); 0 with no regions.
    """
    if len(regions) == 0 or len(boxes) == 0:
        return np.zeros(len(boxes))
    low = np.maximum(boxes[:, None, :2], regions[None, :, :2])  # (N, M, 2) x1, y1
    high = np.minimum(boxes[:, None, 2:], regions[None, :, 2:])  # (N, M, 2) x2, y2
    width, height = (high - low).transpose(2, 0, 1)
    inter = np.where((width > 0) & (height > 0), width * height, 0.0)
    area = (boxes[:, 2] - boxes[:, 0]) * (boxes[:, 3] - boxes[:, 1])
    fraction = np.divide(inter, area[:, None], out=np.zeros_like(inter), where=area[:, None] > 0)
    return fraction.max(axis=1)
