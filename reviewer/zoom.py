"""What each view shows when it zooms to one box (Qt-free): a region of the camera image, of the
bird's-eye plane, and a 3D camera looking at it. A box is KITTI's rect
``(x, y, z, h, w, l, rotation_y)``, (x, y, z) its bottom centre.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from fusion_core.geometry import project_boxes_to_image
from reviewer.orbit import OrbitCamera

#: the part of a zoomed view the box takes, at most (the rest is its surroundings)
BOX_SHARE = 0.4
#: the least a zoomed view shows: pixels of the camera image, metres of the bird's-eye plane
MIN_IMAGE_PX, MIN_BEV_M = 160.0, 10.0


def camera_region(
    box7: np.ndarray, P: np.ndarray, image_shape: tuple[int, int]
) -> tuple[float, float, float, float] | None:
    """(c0, r0, c1, r1) pixels of the image of shape (H, W) to show: the box's projection at
    the middle, the image's aspect ratio, inside the image; None when the box is not in view."""
    projected = project_boxes_to_image(np.asarray(box7, np.float64)[None], P, image_shape)[0]
    if np.isnan(projected).any() or projected[2] <= projected[0] or projected[3] <= projected[1]:
        return None
    image = np.array(image_shape[::-1], np.float64)  # (W, H)
    wanted = np.maximum(projected[2:] - projected[:2], 1.0) / BOX_SHARE
    scale = min(max(*(wanted / image), MIN_IMAGE_PX / image[1]), 1.0)
    size = image * scale
    low = np.clip((projected[:2] + projected[2:]) / 2 - size / 2, 0.0, image - size)
    return float(low[0]), float(low[1]), float(low[0] + size[0]), float(low[1] + size[1])


def bev_region(box7: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(2,) rect (x, z) low and high corners of the bird's-eye square to show about the box."""
    box = np.asarray(box7, np.float64)
    side = max(np.hypot(box[4], box[5]) / BOX_SHARE, MIN_BEV_M)
    return box[[0, 2]] - side / 2, box[[0, 2]] + side / 2


def orbit_on(camera: OrbitCamera, box7: np.ndarray) -> OrbitCamera:
    """``camera`` turned to the box's centre, near enough that the box fills about
    :data:`BOX_SHARE` of its height (its angles kept)."""
    box = np.asarray(box7, np.float64)
    centre = (float(box[0]), float(box[1] - box[3] / 2), float(box[2]))
    diagonal = float(np.linalg.norm(box[3:6]))
    half_fov = np.radians(camera.vertical_fov_deg) / 2
    distance = diagonal / BOX_SHARE / 2 / np.tan(half_fov)
    return replace(camera, target_m=centre, distance_m=max(distance, 3.0))
