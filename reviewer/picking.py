"""Which object a click in a view means (Qt-free): the camera image, the bird's-eye plane, the
3D render. Each returns the fused object's ``object_id``, or None for a click on nothing."""

from __future__ import annotations

import numpy as np

from fusion_core.geometry import bev_corners, project_boxes_to_image
from fusion_core.render import ViewData, Viewpoint

#: a click farther than this from every box (bird's-eye, metres) selects nothing
BEV_REACH_M = 1.0
#: a seed click farther than this from every scan point (bird's-eye, metres) hits none
POINT_REACH_M = 0.5
#: a 3D click farther than this from every projected box centre selects nothing, pixels
SCENE_REACH_PX = 40.0


def pick_in_camera(data: ViewData, uv: tuple[float, float]) -> int | None:
    """The object whose camera mask holds image pixel ``uv`` (u, v), else the one whose
    projected box holds it; the smallest first (the nearer of nested objects)."""
    if data.result is None or not data.result.objects:
        return None
    u, v = uv
    col, row = int(round(u)), int(round(v))
    objects = data.result.objects
    masks = None if data.detections is None else data.detections.mask
    if masks is not None and 0 <= row < masks.shape[1] and 0 <= col < masks.shape[2]:
        hits = [
            (int(masks[o.provenance.camera_index].sum()), o.object_id)
            for o in objects
            if o.provenance is not None
            and o.provenance.camera_index is not None
            and masks[o.provenance.camera_index, row, col]
        ]
        if hits:
            return min(hits)[1]
    regions = project_boxes_to_image(data.fused.array7, data.frame.calib.P2, data.frame.image_shape)
    x1, y1, x2, y2 = regions.T
    with np.errstate(invalid="ignore"):
        inside = (x1 <= u) & (u <= x2) & (y1 <= v) & (v <= y2)
    if not inside.any():
        return None
    area = np.where(inside, (x2 - x1) * (y2 - y1), np.inf)
    return objects[int(np.argmin(area))].object_id


def pick_in_bev(data: ViewData, xz: tuple[float, float]) -> int | None:
    """The object whose bird's-eye footprint holds rect (x, z) ``xz``, the smallest first; else
    the one whose footprint is nearest, within :data:`BEV_REACH_M`."""
    if data.result is None or not data.result.objects:
        return None
    distance = footprint_distance_m(data.fused.array7, np.asarray(xz, np.float64))
    area = data.fused.dimensions[:, 1] * data.fused.dimensions[:, 2]
    order = np.lexsort((area, np.maximum(distance, 0.0)))  # inside (0) first, then nearest
    best = int(order[0])
    return data.result.objects[best].object_id if distance[best] <= BEV_REACH_M else None


def footprint_distance_m(boxes7: np.ndarray, xz: np.ndarray) -> np.ndarray:
    """(N,) bird's-eye distance from rect (x, z) ``xz`` to each (N, 7) box's footprint, metres:
    0 inside, else to its nearest edge."""
    corners = bev_corners(boxes7)  # (N, 4, 2)
    a, b = corners, np.roll(corners, -1, axis=1)
    edge = b - a
    t = np.clip(
        np.einsum("nkd,nkd->nk", xz - a, edge) / np.einsum("nkd,nkd->nk", edge, edge), 0.0, 1.0
    )
    nearest = a + t[..., None] * edge
    to_edge = np.linalg.norm(xz - nearest, axis=-1).min(axis=1)
    cross = edge[..., 0] * (xz[1] - a[..., 1]) - edge[..., 1] * (xz[0] - a[..., 0])
    inside = np.all(cross >= 0, axis=1) | np.all(cross <= 0, axis=1)
    return np.where(inside, 0.0, to_edge)


def pick_in_scene(
    data: ViewData, viewpoint: Viewpoint, size_px: tuple[int, int], click_px: tuple[float, float]
) -> int | None:
    """The object whose box centre, projected into a ``size_px`` (width, height) render from
    ``viewpoint``, is nearest to ``click_px`` (col, row), within :data:`SCENE_REACH_PX`."""
    if data.result is None or not data.result.objects:
        return None
    centres = viewpoint.project(data.fused.center, *size_px)
    distance = np.linalg.norm(centres - np.asarray(click_px, np.float64), axis=1)
    distance = np.where(np.isnan(distance), np.inf, distance)
    best = int(np.argmin(distance))
    return data.result.objects[best].object_id if distance[best] <= SCENE_REACH_PX else None


def nearest_point(data: ViewData, xz: tuple[float, float]) -> int | None:
    """The row of the scan point (``frame.points_velo``) nearest to rect (x, z) ``xz`` in the
    bird's-eye plane, within :data:`POINT_REACH_M`; None when none is."""
    distance = np.hypot(*(data.points_rect[:, [0, 2]] - np.asarray(xz, np.float64)).T)
    best = int(np.argmin(distance)) if len(distance) else None
    return best if best is not None and distance[best] <= POINT_REACH_M else None
