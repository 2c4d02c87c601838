"""The Velodyne HDL-64E as a set of rays, and what those rays meet in a box.

The model: 64 beams at fixed elevations fire from one origin (the velo frame's) every
``azimuth_step_deg`` of the head's turn; every shot that meets a surface returns one point, at
its range along the ray. KITTI's HDL-64E has two blocks of 32 lasers, the upper from +2° down to
about −8.3° (≈ 1/3° apart), the lower from about −8.8° to −24.9° (≈ 1/2° apart). Its azimuth
step in KITTI's scans is 0.18° (≈ 2000 shots per laser per turn at 10 Hz: measured on the shared
scans, twice the 0.08°–0.09° of the datasheet's finest mode). The model ignores the lasers'
offsets from the common origin (centimetres), beam divergence and the rolling shutter of the turn.

A box is cast in the rect frame: rays from the sensor's origin (in rect) through the box in its
own axes (slab test). For the scan's points the ray is the one through each point, so that a
return reads *before* the box (something in front occludes it), *inside* it, or *beyond* it (the
sensor saw through the box's space).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fusion_core.calibration import Calibration
from fusion_core.geometry import BOX_EDGES, box_corners_rect, rect_to_velo

#: points sampled along each edge of a box for its elevations
_EDGE_SAMPLES = 17


@dataclass(frozen=True, slots=True)
class BeamModel:
    """A spinning multi-beam LiDAR: ``elevations_deg`` (B,) of its beams in the velo frame
    (above the horizontal plane positive) and the azimuth step between two shots of a beam."""

    elevations_deg: tuple[float, ...]
    azimuth_step_deg: float

    def rays_in(self, elevation_deg: tuple[float, float], azimuth_deg: tuple[float, float]):
        """(R, 2) (elevation, azimuth) in degrees of the shots within a window of elevations
        and azimuths (low, high), the azimuths on the head's grid of multiples of the step."""
        elevations = np.asarray(self.elevations_deg)
        low, high = elevation_deg
        beams = elevations[(elevations >= low) & (elevations <= high)]
        step = self.azimuth_step_deg
        azimuths = np.arange(np.ceil(azimuth_deg[0] / step), np.floor(azimuth_deg[1] / step) + 1)
        grid = np.stack(np.meshgrid(beams, azimuths * step, indexing="ij"), axis=-1)
        return grid.reshape(-1, 2)


#: KITTI's Velodyne HDL-64E: two blocks of 32 beams, 0.18° between shots at 10 Hz
HDL64E = BeamModel(
    elevations_deg=tuple(np.r_[np.linspace(2.0, -8.33, 32), np.linspace(-8.83, -24.9, 32)]),
    azimuth_step_deg=0.18,
)


def ray_directions(elevation_deg: np.ndarray, azimuth_deg: np.ndarray) -> np.ndarray:
    """(R, 3) unit velo-frame directions of rays at (R,) elevations and azimuths, degrees
    (azimuth 0 along velo +x, 90° along +y)."""
    elevation, azimuth = np.radians(elevation_deg), np.radians(azimuth_deg)
    return np.column_stack(
        [
            np.cos(elevation) * np.cos(azimuth),
            np.cos(elevation) * np.sin(azimuth),
            np.sin(elevation),
        ]
    )


def angles_of(points_velo: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(N,) elevations and (N,) azimuths, degrees, of (N, 3) velo points seen from the origin."""
    elevation = np.degrees(
        np.arctan2(points_velo[:, 2], np.hypot(points_velo[:, 0], points_velo[:, 1]))
    )
    return elevation, np.degrees(np.arctan2(points_velo[:, 1], points_velo[:, 0]))


def angular_window(
    box7: np.ndarray, calib: Calibration
) -> tuple[tuple[float, float], tuple[float, float]] | None:
    """The (low, high) elevations and azimuths, degrees, under which the sensor sees a (7,)
    rect box, the azimuths unwrapped around the box's own; None when the sensor is inside the
    box's footprint (no window bounds it).

    The azimuths' extremes lie at corners; an elevation's may lie inside an edge (the top
    edge's nearest point), so the edges are sampled every 1/16 of their length.
    """
    corners = box_corners_rect(box7)[0]
    start, end = corners[BOX_EDGES[:, 0]], corners[BOX_EDGES[:, 1]]
    steps = np.linspace(0.0, 1.0, _EDGE_SAMPLES)[None, :, None]
    along_edges = rect_to_velo((start[:, None] + steps * (end - start)[:, None]), calib)
    elevation, azimuth = angles_of(along_edges)
    centre = np.degrees(np.arctan2(along_edges[:, 1].mean(), along_edges[:, 0].mean()))
    relative = (azimuth - centre + 180.0) % 360.0 - 180.0
    if relative.max() - relative.min() >= 180.0:
        return None
    return (float(elevation.min()), float(elevation.max())), (
        float(centre + relative.min()),
        float(centre + relative.max()),
    )


def ray_box_intervals(
    origin_rect: np.ndarray, directions_rect: np.ndarray, box7: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(R,) entry and exit ranges, metres, of rays from ``origin_rect`` (3,) along unit
    ``directions_rect`` (R, 3) through a (7,) rect box; entry > exit where a ray misses it."""
    x, y, z, h, w, length, rotation_y = np.asarray(box7, np.float64)
    cos, sin = np.cos(rotation_y), np.sin(rotation_y)
    # rows: the box's length axis, rect y (down), its width axis
    axes = np.array([[cos, 0.0, -sin], [0.0, 1.0, 0.0], [sin, 0.0, cos]])
    start = axes @ (origin_rect - np.array([x, y - h / 2, z]))
    direction = directions_rect @ axes.T
    half = np.array([length, h, w]) / 2
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = (-half - start) / direction
        t2 = (half - start) / direction
    near = np.where(np.isnan(t1), -np.inf, np.minimum(t1, t2))
    far = np.where(np.isnan(t2), np.inf, np.maximum(t1, t2))
    # a ray parallel to a slab outside it never enters
    parallel_out = (direction == 0) & (np.abs(start) > half)
    entry = near.max(axis=1)
    exit_ = np.where(parallel_out.any(axis=1), -np.inf, far.min(axis=1))
    return np.maximum(entry, 0.0), exit_
