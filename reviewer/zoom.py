"""What each view shows when it zooms to one box (Qt-free): a region of the camera image, of the
bird's-eye plane, and a 3D camera looking at it; the camera region zoomed about the cursor and
panned. A box is KITTI's rect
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

Region = tuple[float, float, float, float]  # (c0, r0, c1, r1) pixels of the camera image


def camera_region(box7: np.ndarray, P: np.ndarray, image_shape: tuple[int, int]) -> Region | None:
    """(c0, r0, c1, r1) pixels of the image of shape (H, W) to show: the box's projection at
    the middle, the image's aspect ratio, inside the image; None when the box is not in view."""
    projected = project_boxes_to_image(np.asarray(box7, np.float64)[None], P, image_shape)[0]
    if np.isnan(projected).any() or projected[2] <= projected[0] or projected[3] <= projected[1]:
        return None
    image = np.array(image_shape[::-1], np.float64)  # (W, H)
    wanted = np.maximum(projected[2:] - projected[:2], 1.0) / BOX_SHARE
    scale = min(max(*(wanted / image), MIN_IMAGE_PX / image[1]), 1.0)
    size = image * scale
    return _inside((projected[:2] + projected[2:]) / 2 - size / 2, size, image)


def zoomed_about(
    region: Region | None,
    image_shape: tuple[int, int],
    about_px: tuple[float, float],
    factor: float,
) -> Region | None:
    """``region`` of an image of shape (H, W) (None: all of it) magnified ``factor`` times
    (under 1: shrunk) about the pixel (col, row) ``about_px``, which stays where it is shown;
    kept inside the image and at least :data:`MIN_IMAGE_PX` high; None once it holds it all."""
    image = np.array(image_shape[::-1], np.float64)  # (W, H)
    low, high = (np.zeros(2), image) if region is None else np.reshape(region, (2, 2))
    height = max((high[1] - low[1]) / factor, MIN_IMAGE_PX)
    if height >= image[1]:
        return None
    about = np.asarray(about_px, np.float64)
    shrink = height / (high[1] - low[1])
    return _inside(about - (about - low) * shrink, (high - low) * shrink, image)


def panned(
    region: Region | None, image_shape: tuple[int, int], d_col: float, d_row: float
) -> Region | None:
    """``region`` (None: all of the image, which stays so) moved by (d_col, d_row) pixels of the
    image of shape (H, W), kept inside it."""
    if region is None:
        return None
    low, high = np.reshape(region, (2, 2))
    return _inside(low + (d_col, d_row), high - low, np.array(image_shape[::-1], np.float64))


def _inside(low: np.ndarray, size: np.ndarray, image: np.ndarray) -> Region:
    """The region of ``size`` at ``low``, shifted to lie inside an image of (W, H) ``image``."""
    low = np.clip(low, 0.0, image - size)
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
