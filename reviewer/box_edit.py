"""The geometry of the bird's-eye editor's gestures on one box (Qt-free): move, rotate, resize.

A box is KITTI's rect ``(x, y, z, h, w, l, rotation_y)`` with (x, y, z) its bottom centre; in
the bird's-eye plane (rect x, z) its length axis is ``(cos θ, −sin θ)`` and its width axis
``(sin θ, cos θ)``. Only x, z, w, l and rotation_y change here: y and h stay.
"""

from __future__ import annotations

import numpy as np

from fusion_core.geometry import box_corners_rect, wrap_angle

MIN_SIDE_M = 0.2


def axes(rotation_y: float) -> tuple[np.ndarray, np.ndarray]:
    """The (2,) length and width unit axes of a box in the rect (x, z) plane."""
    c, s = np.cos(rotation_y), np.sin(rotation_y)
    return np.array([c, -s]), np.array([s, c])


def moved(box7: np.ndarray, dx_m: float, dz_m: float) -> np.ndarray:
    """The box shifted by (dx, dz) metres in the rect (x, z) plane."""
    box = np.array(box7, np.float64)
    box[0] += dx_m
    box[2] += dz_m
    return box


def moved_along(box7: np.ndarray, forward_m: float, left_m: float) -> np.ndarray:
    """The box shifted along its own axes: ``forward_m`` along its heading (the length axis),
    ``left_m`` across it, to its left seen from above (the width axis), metres."""
    length_axis, width_axis = axes(np.asarray(box7, np.float64)[6])
    dx, dz = forward_m * length_axis + left_m * width_axis
    return moved(box7, dx, dz)


def rotated(box7: np.ndarray, angle_rad: float) -> np.ndarray:
    """The box turned about its centre: rotation_y + ``angle_rad``, wrapped to [−π, π)."""
    box = np.array(box7, np.float64)
    box[6] = float(wrap_angle(np.array([box[6] + angle_rad]))[0])
    return box


def rotated_towards(box7: np.ndarray, xz_m: np.ndarray) -> np.ndarray:
    """The box turned about its centre so that its front (the +length side) faces ``xz_m``."""
    box = np.array(box7, np.float64)
    dx, dz = np.asarray(xz_m, np.float64) - box[[0, 2]]
    box[6] = float(np.arctan2(-dz, dx))  # (cos θ, −sin θ) ∥ (dx, dz)
    return box


#: (4, 2) the (length, width) signs of the footprint corners, in the order of
#: :func:`~fusion_core.geometry.box_corners_rect`'s bottom corners
CORNER_SIGNS = np.array([[1, 1], [1, -1], [-1, -1], [-1, 1]], np.float64)


def corners(box7: np.ndarray) -> np.ndarray:
    """(4, 2) rect (x, z) footprint corners, in :data:`CORNER_SIGNS` order."""
    return box_corners_rect(np.asarray(box7, np.float64)[None])[0, :4][:, [0, 2]]


def resized(box7: np.ndarray, corner: int, xz_m: np.ndarray) -> np.ndarray:
    """The box with footprint corner ``corner`` (in :data:`CORNER_SIGNS` order) dragged to
    ``xz_m`` and the opposite corner held; heading kept, no side under :data:`MIN_SIDE_M`."""
    box = np.array(box7, np.float64)
    length_axis, width_axis = axes(box[6])
    sign_l, sign_w = CORNER_SIGNS[corner]
    fixed = corners(box)[(corner + 2) % 4]
    offset = np.asarray(xz_m, np.float64) - fixed
    length = max(sign_l * float(offset @ length_axis), MIN_SIDE_M)
    width = max(sign_w * float(offset @ width_axis), MIN_SIDE_M)
    centre = fixed + sign_l * length / 2 * length_axis + sign_w * width / 2 * width_axis
    box[[0, 2]] = centre
    box[4], box[5] = width, length
    return box


def resized_by(box7: np.ndarray, d_length_m: float, d_width_m: float) -> np.ndarray:
    """The box grown (or shrunk) about its centre by these amounts, metres."""
    box = np.array(box7, np.float64)
    box[5] = max(box[5] + d_length_m, MIN_SIDE_M)
    box[4] = max(box[4] + d_width_m, MIN_SIDE_M)
    return box


def lifted(box7: np.ndarray, up_m: float) -> np.ndarray:
    """The box raised by ``up_m`` metres (lowered when negative): rect y points down."""
    box = np.array(box7, np.float64)
    box[1] -= up_m
    return box


def heightened(box7: np.ndarray, d_height_m: float) -> np.ndarray:
    """The box made taller (shorter when negative) on the bottom it stands on."""
    box = np.array(box7, np.float64)
    box[3] = max(box[3] + d_height_m, MIN_SIDE_M)
    return box
