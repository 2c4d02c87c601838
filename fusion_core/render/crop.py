"""Crops of any view around one object, for galleries: a region, padded to the crop's aspect."""

from __future__ import annotations

import cv2
import numpy as np

from fusion_core.geometry import bev_corners, project_boxes_to_image
from fusion_core.model import Boxes3D
from fusion_core.render.bev import BevView
from fusion_core.render.style import BACKGROUND_COLOUR


def crop(
    image: np.ndarray,
    region_xyxy: np.ndarray,
    size_px: tuple[int, int] = (240, 180),
    margin: float = 0.25,
) -> np.ndarray:
    """(size_px[1], size_px[0], 3) uint8 crop of (H, W, 3) ``image`` around ``region_xyxy``.

    The region (pixels x1, y1, x2, y2) is grown by ``margin`` of its size on each side, then
    widened or heightened to the crop's aspect about its centre; parts outside the image are
    filled with the background colour. Then it is resized to ``size_px`` (width, height).
    """
    width_px, height_px = size_px
    x1, y1, x2, y2 = np.asarray(region_xyxy, np.float64)
    cx, cy = (x1 + x2) / 2, (y1 + y2) / 2
    w = max(x2 - x1, 1.0) * (1 + 2 * margin)
    h = max(y2 - y1, 1.0) * (1 + 2 * margin)
    w, h = max(w, h * width_px / height_px), max(h, w * height_px / width_px)
    left, top = int(np.floor(cx - w / 2)), int(np.floor(cy - h / 2))
    right, bottom = int(np.ceil(cx + w / 2)), int(np.ceil(cy + h / 2))
    canvas = np.full((bottom - top, right - left, 3), BACKGROUND_COLOUR, np.uint8)
    rows = slice(max(top, 0), min(bottom, image.shape[0]))
    cols = slice(max(left, 0), min(right, image.shape[1]))
    if rows.start < rows.stop and cols.start < cols.stop:
        canvas[rows.start - top : rows.stop - top, cols.start - left : cols.stop - left] = image[
            rows, cols
        ]
    interpolation = cv2.INTER_AREA if canvas.shape[1] > width_px else cv2.INTER_LINEAR
    return cv2.resize(canvas, (width_px, height_px), interpolation=interpolation)


def camera_region(box: Boxes3D, P: np.ndarray, image_shape: tuple[int, int]) -> np.ndarray | None:
    """(4,) xyxy pixel region of a length-1 box's projection, clipped to the image; None when
    none of it is in view."""
    region = project_boxes_to_image(box.array7, P, image_shape)[0]
    if np.isnan(region).any() or region[2] <= region[0] or region[3] <= region[1]:
        return None
    return region


def bev_region(box: Boxes3D, view: BevView, min_extent_m: float = 8.0) -> np.ndarray:
    """(4,) xyxy pixel region of a length-1 box's footprint, at least ``min_extent_m`` across."""
    pixels = view.to_pixel(bev_corners(box.array7)[0])
    centre = pixels.mean(axis=0)
    half = np.maximum(
        (pixels.max(axis=0) - pixels.min(axis=0)) / 2, min_extent_m / view.metres_per_pixel / 2
    )
    return np.concatenate([centre - half, centre + half])
