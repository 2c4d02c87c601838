"""The anchor grid of the KITTI 3-class model, in the velo frame."""

from __future__ import annotations

import numpy as np

from fusion_core.sources.pointpillars.config import PointPillarsConfig


def anchor_grid(config: PointPillarsConfig, convention: str = "zhulf0804") -> np.ndarray:
    """(rows, cols, n_classes, n_rotations, 7) float64 anchors, one per head cell, class and yaw.

    Each anchor is ``[x, y, z, size_a, size_b, h, yaw]`` with (x, y) the cell centre and z the
    class's bottom height. zhulf0804's convention (``size_a, size_b`` = width, length; at yaw 0
    the width runs along velo x) or mmdetection3d ≥ 1.0's (``size_a, size_b`` = length, width;
    at yaw 0 the length runs along velo x). The flattened order is the head's anchor order.
    """
    rows, cols = config.head_shape
    x0, y0, _, x1, y1, _ = config.point_range_m
    x = x0 + (np.arange(cols) + 0.5) * (x1 - x0) / cols
    y = y0 + (np.arange(rows) + 0.5) * (y1 - y0) / rows
    n_classes, n_rot = len(config.anchor_classes), len(config.anchor_rotations_rad)
    anchors = np.empty((rows, cols, n_classes, n_rot, 7))
    anchors[..., 0] = x[None, :, None, None]
    anchors[..., 1] = y[:, None, None, None]
    for k, anchor in enumerate(config.anchor_classes):
        sizes = (anchor.width_m, anchor.length_m)
        if convention == "mmdet3d":
            sizes = sizes[::-1]
        anchors[:, :, k, :, 2] = anchor.bottom_z_m
        anchors[:, :, k, :, 3:6] = (*sizes, anchor.height_m)
    anchors[..., 6] = np.asarray(config.anchor_rotations_rad)
    return anchors
