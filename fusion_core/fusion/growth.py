"""Growing a lifted cluster into the whole scan, for objects the image shows only in part.

A camera object cut by the image border (or partly hidden) lifts to the LiDAR points of its
visible part only, and a box fitted to them lands on that part. The LiDAR sees all round, so
the rest of the object is usually in the scan: the lifted cluster seeds a DBSCAN region growing
among the scan's above-ground points (outside the image too) within the class's reach, the
diagonal of its size prior from the seed's centroid, and below its height plus three spreads.
A growth beyond what the class can measure (the object merged with a wall or a neighbour) is
not trusted: the seed is kept.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from fusion_core.fusion.clustering import dbscan
from fusion_core.fusion.priors import ClassPrior
from fusion_core.geometry import rect_to_velo, velo_to_rect
from fusion_core.model import Calibration
from fusion_core.pointcloud import GroundPlane, fit_axes_pca

#: the velo frame's horizontal plane is within a degree of the rect frame's: a velo-frame
#: square this much wider than the reach holds every point within reach in rect, metres
VELO_SLACK_M = 0.25


@dataclass(frozen=True, slots=True, eq=False)
class GrownCluster:
    """``points_rect`` (M, 3) the grown cluster (the seed's points first), ``added`` how many
    scan points growth joined to the seed, ``note`` what was done, in words, and
    ``largest_side_m`` the longer side of its BEV footprint along its principal axes, metres."""

    points_rect: np.ndarray
    added: int
    note: str
    largest_side_m: float


def largest_bev_side_m(points_rect: np.ndarray) -> float:
    """The longer side of the BEV (x, z) footprint of (N, 3) rect points along their principal
    axes, metres (0 for fewer than two points)."""
    if len(points_rect) < 2:
        return 0.0
    _, extent = fit_axes_pca(points_rect[:, [0, 2]])
    return float((extent[:, 1] - extent[:, 0]).max())


@dataclass(frozen=True, slots=True, eq=False)
class WholeScan:
    """A frame's whole scan (outside the image too): ``points_velo`` (N, 3+) velo frame, the
    ``calib`` to take them to rect, the ``ground`` plane (rect) and the ``clearance_m`` above it
    below which points are road."""

    points_velo: np.ndarray
    calib: Calibration
    ground: GroundPlane
    clearance_m: float

    def near(self, center_rect: np.ndarray, radius_m: float) -> tuple[np.ndarray, np.ndarray]:
        """The (K, 3) rect points above the ground within BEV ``radius_m`` of the (3,) rect
        ``center_rect``, and their (K,) heights above the ground. Only the points in a velo
        square around the centre are converted."""
        center_velo = rect_to_velo(np.asarray(center_rect, np.float64)[None], self.calib)[0]
        x, y = self.points_velo[:, 0], self.points_velo[:, 1]
        cx, cy = center_velo[:2].astype(x.dtype)
        half = radius_m + VELO_SLACK_M
        # one test per axis: a row-wise all() over (N, 2) costs 30 times as much
        square = (np.abs(x - cx) <= half) & (np.abs(y - cy) <= half)
        points = velo_to_rect(np.asarray(self.points_velo[square, :3], np.float64), self.calib)
        height = self.ground.height(points)
        reach = np.hypot(points[:, 0] - center_rect[0], points[:, 2] - center_rect[2])
        keep = (height > self.clearance_m) & (reach <= radius_m)
        return points[keep], height[keep]


def grow_cluster(
    seed_rect: np.ndarray,
    scan: WholeScan,
    prior: ClassPrior,
    eps_m: float,
    min_samples: int,
) -> GrownCluster:
    """The (K, 3) rect ``seed_rect`` grown by DBSCAN among the ``scan``'s above-ground points
    within the class's reach (BEV, from the seed's centroid) and below its height."""
    h, w, length = prior.hwl_m
    spread_h, _, spread_l = prior.spread_hwl_m
    reach = float(np.hypot(length, w))
    candidates, height = scan.near(seed_rect.mean(axis=0), reach)
    candidates = candidates[height < h + 3 * spread_h]
    if not len(candidates):
        return _seed(seed_rect, "no scan points within the class's reach")
    labels = dbscan(np.vstack([seed_rect, candidates]), eps_m, min_samples)
    seed_labels = np.unique(labels[: len(seed_rect)])
    seed_labels = seed_labels[seed_labels >= 0]
    joined = np.isin(labels[len(seed_rect) :], seed_labels)
    extra = candidates[joined]
    if len(extra):  # the seed's own points are scan points too
        gap, _ = cKDTree(seed_rect).query(extra, distance_upper_bound=1e-4)
        extra = extra[~np.isfinite(gap)]
    points = np.vstack([seed_rect, extra])
    side = largest_bev_side_m(points)
    limit = length + 3 * spread_l
    if side > limit:
        return _seed(
            seed_rect,
            f"growth rejected: {len(extra)} scan points would span {side:.1f} m"
            f" > the class's length + 3 spreads {limit:.1f} m",
        )
    return GrownCluster(points, len(extra), f"grown by {len(extra)} scan points", side)


def _seed(seed_rect: np.ndarray, note: str) -> GrownCluster:
    """The seed kept as it is."""
    return GrownCluster(seed_rect, 0, note, largest_bev_side_m(seed_rect))
