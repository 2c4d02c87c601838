"""The geometry of the side and front views of one box (Qt-free): the points in and around it
in the box's own frame, which handle a click means, and the box a drag of it makes.

A view is a plane of the box's frame: horizontal ``across`` metres along one of its axes from
its centre (:data:`SIDE`: the length axis, front to the right, seen from the box's right;
:data:`FRONT`: the width axis, its left to the right, seen from its front), vertical ``up``
metres of rect elevation (``−y``; the ground is at about −1.65). ``depth`` is along the other
footprint axis. A box is KITTI's rect ``(x, y, z, h, w, l, rotation_y)``, (x, y, z) its bottom
centre; a drag keeps its heading.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from reviewer.box_edit import MIN_SIDE_M, axes

SIDE, FRONT = "side", "front"
#: the handles of a view: its top and bottom edges, its ends (side) or sides (front), the body
TOP, BOTTOM, PLUS, MINUS, BODY = "top", "bottom", "plus", "minus", "body"
#: metres shown around the box in each view
MARGIN_M = 1.0


@dataclass(frozen=True, slots=True)
class Extent:
    """The box's rectangle in a view: ``across`` from ``left`` to ``right``, ``up`` from
    ``bottom`` to ``top`` (metres)."""

    left: float
    right: float
    bottom: float
    top: float


def view_axes(box7: np.ndarray, view: str) -> tuple[np.ndarray, np.ndarray]:
    """(2,) rect (x, z) unit vectors of ``view``'s horizontal axis and of its depth."""
    length_axis, width_axis = axes(float(box7[6]))
    return (length_axis, width_axis) if view == SIDE else (width_axis, length_axis)


def _half_sizes(box7: np.ndarray, view: str) -> tuple[float, float]:
    """Half the box's size across ``view`` and in its depth, metres."""
    length, width = float(box7[5]), float(box7[4])
    return (length / 2, width / 2) if view == SIDE else (width / 2, length / 2)


def extent(box7: np.ndarray, view: str) -> Extent:
    """The box's own rectangle in ``view`` (its centre at ``across`` 0)."""
    half, _ = _half_sizes(box7, view)
    bottom = -float(box7[1])
    return Extent(-half, half, bottom, bottom + float(box7[3]))


def project(
    points_rect: np.ndarray, box7: np.ndarray, view: str, margin_m: float = MARGIN_M
) -> tuple[np.ndarray, np.ndarray]:
    """The points within ``margin_m`` of the box, in ``view``: (K, 2) ``(across, up)`` metres
    and (K,) bool, whether each lies inside the box. ``points_rect``: (N, 3) rect."""
    box = np.asarray(box7, np.float64)
    across_axis, depth_axis = view_axes(box, view)
    offset = points_rect[:, [0, 2]] - box[[0, 2]]
    across, depth, up = offset @ across_axis, offset @ depth_axis, -points_rect[:, 1]
    half, half_depth = _half_sizes(box, view)
    shown = extent(box, view)
    near = (
        (np.abs(across) <= half + margin_m)
        & (np.abs(depth) <= half_depth + margin_m)
        & (up >= shown.bottom - margin_m)
        & (up <= shown.top + margin_m)
    )
    inside = (
        (np.abs(across[near]) <= half)
        & (np.abs(depth[near]) <= half_depth)
        & (up[near] >= shown.bottom)
        & (up[near] <= shown.top)
    )
    return np.stack([across[near], up[near]], axis=1), inside


def handle_at(
    box7: np.ndarray, view: str, at: tuple[float, float], tolerance_m: float
) -> str | None:
    """The handle of ``view`` at ``at`` = (across, up) metres: the nearest edge within
    ``tolerance_m`` (:data:`TOP`, :data:`BOTTOM`, :data:`PLUS` the right end or side,
    :data:`MINUS` the left), else :data:`BODY` inside the box, else None."""
    shown, (across, up) = extent(box7, view), at
    within_across = shown.left - tolerance_m <= across <= shown.right + tolerance_m
    within_up = shown.bottom - tolerance_m <= up <= shown.top + tolerance_m
    distances = {
        TOP: abs(up - shown.top) if within_across else np.inf,
        BOTTOM: abs(up - shown.bottom) if within_across else np.inf,
        PLUS: abs(across - shown.right) if within_up else np.inf,
        MINUS: abs(across - shown.left) if within_up else np.inf,
    }
    nearest = min(distances, key=distances.get)
    if distances[nearest] <= tolerance_m:
        return nearest
    inside = shown.left <= across <= shown.right and shown.bottom <= up <= shown.top
    return BODY if inside else None


def dragged(
    box7: np.ndarray, view: str, handle: str, d_across_m: float, d_up_m: float
) -> np.ndarray:
    """The box after ``handle`` of ``view`` is dragged by (``d_across_m``, ``d_up_m``): an edge
    moves and the opposite one stays (no side under :data:`~reviewer.box_edit.MIN_SIDE_M`);
    the body moves the whole box along the view's axis and up."""
    box = np.array(box7, np.float64)
    across_axis, _ = view_axes(box, view)
    size_index = 5 if view == SIDE else 4  # l or w
    if handle == BODY:
        box[[0, 2]] += d_across_m * across_axis
        box[1] -= d_up_m
    elif handle == TOP:
        box[3] = max(box[3] + d_up_m, MIN_SIDE_M)
    elif handle == BOTTOM:
        top = -box[1] + box[3]
        bottom = min(-box[1] + d_up_m, top - MIN_SIDE_M)
        box[1], box[3] = -bottom, top - bottom
    elif handle in (PLUS, MINUS):
        sign = 1.0 if handle == PLUS else -1.0
        size = max(box[size_index] + sign * d_across_m, MIN_SIDE_M)
        box[[0, 2]] += sign * (size - box[size_index]) / 2 * across_axis
        box[size_index] = size
    else:
        raise ValueError(
            f"handle: expected one of {TOP, BOTTOM, PLUS, MINUS, BODY}, got {handle!r}"
        )
    return box
