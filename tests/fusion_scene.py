"""Constructed frames for the fusion tests: known points, masks and boxes on a real KITTI calib."""

from __future__ import annotations

import cv2
import numpy as np

from fusion_core.geometry import rect_to_image, rect_to_velo
from fusion_core.kitti import read_calib
from fusion_core.model import Boxes3D, Calibration, Detections2D, Frame

IMAGE_SHAPE = (375, 1242)
CAMERA_HEIGHT_M = 1.65


def kitti_calib(kitti_root) -> Calibration:
    return read_calib(kitti_root / "training" / "calib" / "000000.txt")


def frame_of(calib: Calibration, points_rect: np.ndarray, frame_id: str = "000000") -> Frame:
    """A frame whose scan is the given (N, 3) rect points (reflectance 0) and a black image."""
    velo = np.zeros((len(points_rect), 4), np.float32)
    velo[:, :3] = rect_to_velo(points_rect, calib)
    return Frame.from_arrays(frame_id, calib, np.zeros((*IMAGE_SHAPE, 3), np.uint8), velo)


def grid(low, high, step) -> np.ndarray:
    """(N, 3) points on a regular grid over the box [low, high] (per axis), step metres."""
    axes = [np.arange(lo, hi + 1e-9, step) for lo, hi in zip(low, high, strict=True)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)


def solid_box(center, hwl, yaw: float, step: float = 0.1) -> np.ndarray:
    """(N, 3) rect points filling a box with geometric centre ``center`` and size (h, w, l)."""
    h, w, length = hwl
    local = grid((-length / 2, -h / 2, -w / 2), (length / 2, h / 2, w / 2), step)
    cos, sin = np.cos(yaw), np.sin(yaw)
    # local x along the length axis (cos, -sin) in (x, z); local z along the width (sin, cos)
    x = local[:, 0] * cos + local[:, 2] * sin
    z = -local[:, 0] * sin + local[:, 2] * cos
    return np.column_stack([x, local[:, 1], z]) + np.asarray(center, float)


def ground(x_range=(-15, 15), z_range=(3, 45), step=0.4) -> np.ndarray:
    """(N, 3) points of a flat road CAMERA_HEIGHT_M below the camera."""
    pts = grid((x_range[0], 0, z_range[0]), (x_range[1], 0, z_range[1]), step)
    pts[:, 1] = CAMERA_HEIGHT_M
    return pts


def hull_mask(calib: Calibration, points_rect: np.ndarray, grow_px: int = 1) -> np.ndarray:
    """(H, W) bool: the filled convex hull of the points' projections into image_2, grown by
    ``grow_px`` so that every point's pixel is inside."""
    uv, _ = rect_to_image(points_rect, calib.P2)
    mask = np.zeros(IMAGE_SHAPE, np.uint8)
    hull = cv2.convexHull(np.floor(uv).astype(np.int32))
    cv2.fillConvexPoly(mask, hull, 1)
    if grow_px:
        mask = cv2.dilate(mask, np.ones((2 * grow_px + 1,) * 2, np.uint8))
    return mask.astype(bool)


def detections(names, scores, masks) -> Detections2D:
    """Detections2D of full-image masks, boxes from the masks' extents."""
    masks = np.asarray(masks, bool).reshape(-1, *IMAGE_SHAPE)
    boxes = []
    for mask in masks:
        rows, cols = np.flatnonzero(mask.any(1)), np.flatnonzero(mask.any(0))
        boxes.append([cols[0], rows[0], cols[-1] + 1, rows[-1] + 1])
    return Detections2D(
        np.asarray(names, "<U16"),
        np.asarray(scores, float),
        np.asarray(boxes, float).reshape(-1, 4),
        masks,
    )


def lidar_boxes(names, centers, hwl, yaws, scores) -> Boxes3D:
    """Boxes3D with the given geometric centres (rect), sizes (h, w, l), yaws and scores."""
    centers = np.asarray(centers, float).reshape(-1, 3)
    hwl = np.asarray(hwl, float).reshape(-1, 3)
    bottom = centers + np.column_stack(
        [np.zeros(len(centers)), hwl[:, 0] / 2, np.zeros(len(centers))]
    )
    return Boxes3D.create(names, bottom, hwl, yaws, score=scores)
