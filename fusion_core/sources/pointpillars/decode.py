"""From the head's maps to boxes: anchor decoding, the direction classifier, rotated BEV NMS.

Output boxes follow zhulf0804's LiDAR convention (the layout of
``../shared/kitti/detections/pointpillars_zhulf0804``): (N, 7) ``[x, y, z, w, l, h, yaw]`` with
(x, y, z) the bottom centre in velo, KITTI's width, length and height, and yaw equal to KITTI's
rotation_y. :func:`fusion_core.geometry.boxes_lidar_bottom_to_rect` takes them to the rect frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fusion_core.geometry import bev_iou, greedy_nms, wrap_angle
from fusion_core.sources.pointpillars.config import PointPillarsConfig


@dataclass(frozen=True, slots=True)
class LidarDetections:
    """N boxes in zhulf0804's LiDAR convention (module docstring), best score first.

    ``boxes``: (N, 7) float64; ``score``: (N,) float64 in [0, 1]; ``label``: (N,) int64 index
    into the config's ``class_names``.
    """

    boxes: np.ndarray
    score: np.ndarray
    label: np.ndarray

    @classmethod
    def empty(cls) -> LidarDetections:
        return cls(np.zeros((0, 7)), np.zeros(0), np.zeros(0, np.int64))

    def __len__(self) -> int:
        return len(self.score)

    def __getitem__(self, index) -> LidarDetections:
        return LidarDetections(self.boxes[index], self.score[index], self.label[index])


def decode_deltas(anchors: np.ndarray, deltas: np.ndarray) -> np.ndarray:
    """(M, 7) anchors and (M, 7) regressed deltas -> (M, 7) boxes (same convention as anchors).

    x, y move by the deltas times the anchor's BEV diagonal; the bottom z is recovered from the
    regressed centre height; sizes scale by exp(delta); yaw adds the delta (direction not yet
    resolved, see :func:`resolve_direction`).
    """
    anchors = np.asarray(anchors, np.float64)
    deltas = np.asarray(deltas, np.float64)
    diagonal = np.hypot(anchors[:, 3], anchors[:, 4])
    sizes = anchors[:, 3:6] * np.exp(deltas[:, 3:6])
    center_z = deltas[:, 2] * anchors[:, 5] + anchors[:, 2] + anchors[:, 5] / 2
    return np.column_stack(
        [
            anchors[:, 0] + deltas[:, 0] * diagonal,
            anchors[:, 1] + deltas[:, 1] * diagonal,
            center_z - sizes[:, 2] / 2,
            sizes,
            anchors[:, 6] + deltas[:, 6],
        ]
    )


def resolve_direction(yaw: np.ndarray, direction_bin: np.ndarray, convention: str) -> np.ndarray:
    """(M,) regressed yaws and (M,) direction-classifier bins (0/1) -> (M,) yaws.

    The regression only fixes the box's axis (yaw modulo π); the bin picks the half turn.
    zhulf0804: bin 1 → yaw in [-π, 0), bin 0 → [0, π). mmdetection3d ≥ 1.0 (dir_offset -π/2):
    bin 0 → [-π/2, π/2), bin 1 → [π/2, 3π/2).
    """
    yaw = np.asarray(yaw, np.float64)
    flip = np.asarray(direction_bin, np.float64)
    if convention == "mmdet3d":
        return _limit_period(yaw + np.pi / 2, 0.0) - np.pi / 2 + flip * np.pi
    return _limit_period(yaw, 1.0) + (1.0 - flip) * np.pi


def _limit_period(value: np.ndarray, offset: float) -> np.ndarray:
    """value wrapped into [-offset·π, (1 − offset)·π)."""
    return value - np.floor(value / np.pi + offset) * np.pi


def to_zhulf0804_boxes(boxes: np.ndarray, convention: str) -> np.ndarray:
    """(M, 7) decoded boxes of ``convention`` -> (M, 7) in zhulf0804's convention.

    mmdetection3d ≥ 1.0 boxes ``[x, y, z, l, w, h, heading]`` (heading about velo z, 0 along +x,
    bottom centre) have rotation_y = −heading − π/2.
    """
    if convention != "mmdet3d":
        return boxes
    return np.column_stack(
        [boxes[:, :3], boxes[:, 4], boxes[:, 3], boxes[:, 5], wrap_angle(-boxes[:, 6] - np.pi / 2)]
    )


def bev_iou_lidar(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(N, M) exact bird's-eye IoU of (N, 7) and (M, 7) zhulf0804-convention boxes.

    Uses :func:`fusion_core.geometry.bev_iou` on the boxes turned into the camera-like frame
    (x, z) = (−y_velo, x_velo), a rotation of the BEV plane, which leaves IoU unchanged.
    """
    return bev_iou(_camera_like(a), _camera_like(b))


def _camera_like(boxes: np.ndarray) -> np.ndarray:
    boxes = np.asarray(boxes, np.float64).reshape(-1, 7)
    x, y, z, w, length, h, yaw = boxes.T
    return np.column_stack([-y, -z, x, h, w, length, yaw])


def rotated_nms(boxes: np.ndarray, score: np.ndarray, iou_threshold: float) -> np.ndarray:
    """Greedy NMS of (N, 7) zhulf0804-convention boxes: indices kept, best score first.

    A box is dropped when its BEV IoU with a kept, higher-scored box exceeds ``iou_threshold``.
    """
    return greedy_nms(bev_iou_lidar(boxes, boxes) > iou_threshold, score)


def decode_head(
    cls_logits: np.ndarray,
    box_deltas: np.ndarray,
    dir_logits: np.ndarray,
    anchors: np.ndarray,
    config: PointPillarsConfig,
    convention: str = "zhulf0804",
) -> LidarDetections:
    """The head's maps -> detections, as zhulf0804's test path (and mmdetection3d's) does it.

    ``cls_logits`` (A·C, H, W), ``box_deltas`` (A·7, H, W), ``dir_logits`` (A·2, H, W) for A
    anchors per cell and C classes (batch dimension removed); ``anchors`` from
    :func:`~fusion_core.sources.pointpillars.anchors.anchor_grid`. Keeps the ``nms_pre`` anchors
    of best class score, decodes them, then per class: score threshold, rotated NMS; finally the
    direction bin and the ``max_detections`` best, and the ``output_range_m`` filter.
    """
    n_classes = len(config.anchor_classes)
    per_cell, rows, cols = len(cls_logits) // n_classes, *cls_logits.shape[1:]
    anchors = anchors.reshape(-1, 7)
    if per_cell * rows * cols != len(anchors):
        raise ValueError(f"head maps of shape {cls_logits.shape} do not fit {len(anchors)} anchors")
    logits = cls_logits.reshape(per_cell, n_classes, rows, cols)

    # anchor index = (row · cols + col) · per_cell + a, the anchor grid's flattened order
    best = logits.max(axis=1).transpose(1, 2, 0).reshape(-1)
    top = np.argpartition(-best, min(config.nms_pre, len(best)) - 1)[: config.nms_pre]
    cell, a = np.divmod(top, per_cell)
    row, col = np.divmod(cell, cols)
    top_logits = logits[a, :, row, col].astype(np.float64)  # (k, C)
    scores = 1.0 / (1.0 + np.exp(-top_logits))
    boxes = decode_deltas(anchors[top], box_deltas.reshape(per_cell, 7, rows, cols)[a, :, row, col])
    direction = dir_logits.reshape(per_cell, 2, rows, cols)[a, :, row, col].argmax(axis=1)
    # one IoU matrix for all classes (they share the candidates); yaw modulo π is enough for it
    footprints = to_zhulf0804_boxes(boxes, convention)
    passing_any = np.flatnonzero((scores > config.score_threshold).any(axis=1))
    iou = np.zeros((len(boxes), len(boxes)))
    iou[np.ix_(passing_any, passing_any)] = bev_iou_lidar(
        footprints[passing_any], footprints[passing_any]
    )

    kept_boxes, kept_scores, kept_labels = [], [], []
    for label in range(n_classes):
        passing = np.flatnonzero(scores[:, label] > config.score_threshold)
        if len(passing) == 0:
            continue
        class_iou = iou[np.ix_(passing, passing)]
        keep = passing[greedy_nms(class_iou > config.nms_iou_threshold, scores[passing, label])]
        yaw = resolve_direction(boxes[keep, 6], direction[keep], convention)
        kept_boxes.append(to_zhulf0804_boxes(np.column_stack([boxes[keep, :6], yaw]), convention))
        kept_scores.append(scores[keep, label])
        kept_labels.append(np.full(len(keep), label, np.int64))
    if not kept_boxes:
        return LidarDetections.empty()
    result = LidarDetections(
        np.concatenate(kept_boxes), np.concatenate(kept_scores), np.concatenate(kept_labels)
    )
    result = result[np.argsort(-result.score, kind="stable")[: config.max_detections]]
    low, high = np.asarray(config.output_range_m[:3]), np.asarray(config.output_range_m[3:])
    inside = np.all((result.boxes[:, :3] > low) & (result.boxes[:, :3] < high), axis=1)
    return result[inside]
