"""Step 2, lifting: a 2D detection's mask → its LiDAR points → the object's 3D centre.

The points above the ground whose pixel lies inside the (eroded) mask are clustered by DBSCAN;
the dominant cluster is the object (clusters within ``cluster_tie_ratio`` of the largest tie,
and the nearest in depth wins: an occluder in front of a background is what the mask shows).

The LiDAR sees only the faces turned to it, so the cluster's centroid lies on the visible
surface, nearer the sensor than the box centre the LiDAR detectors report. With
``center_correction`` the centroid is pushed back along the horizontal viewing ray by half of
what the visible part misses of the class's mean depth along a ray (the prior's
``2 (l + w) / π``, minus the depth the cluster already spans).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from fusion_core.config import LiftingConfig
from fusion_core.fusion.clustering import found_clusters
from fusion_core.fusion.points_in_view import PointsInView
from fusion_core.fusion.priors import ClassPrior
from fusion_core.model import Detections2D


@dataclass(frozen=True, slots=True, eq=False)
class LiftedObject:
    """The 3D support of one camera detection.

    ``points_rect``: (K, 3) rect points of the dominant cluster (K = 0 without support).
    ``mask_points``: points above the ground inside the mask, before clustering.
    ``center``: (3,) rect centre to match box centres with (corrected centroid), None without
    support, when ``reason`` says why.
    ``correction_m``: how far ``center`` lies behind ``centroid`` along the viewing ray.
    """

    points_rect: np.ndarray
    mask_points: int
    center: np.ndarray | None
    correction_m: float
    reason: str

    @property
    def supported(self) -> bool:
        """At least ``min_points`` cluster points: the object has a 3D centre."""
        return self.center is not None

    @property
    def point_count(self) -> int:
        return len(self.points_rect)

    @property
    def centroid(self) -> np.ndarray | None:
        """(3,) rect mean of the cluster's points, or None without support."""
        return self.points_rect.mean(axis=0) if self.supported else None

    @property
    def depth_range_m(self) -> tuple[float, float] | None:
        """(nearest, farthest) rect z of the cluster, metres, or None without support."""
        if not self.supported:
            return None
        return float(self.points_rect[:, 2].min()), float(self.points_rect[:, 2].max())


def mask_pixels_of(detections: Detections2D, index: int, erosion_px: int) -> np.ndarray:
    """(H, W) bool pixels of detection ``index``: its mask eroded by ``erosion_px``. A mask
    that erosion would empty is used as it is."""
    mask = detections.mask[index]
    if erosion_px <= 0:
        return mask
    x1, y1, x2, y2 = np.round(detections.xyxy[index]).astype(int)
    height, width = mask.shape
    pad = erosion_px + 1
    r0, r1 = max(y1 - pad, 0), min(y2 + pad + 1, height)
    c0, c1 = max(x1 - pad, 0), min(x2 + pad + 1, width)
    kernel = np.ones((2 * erosion_px + 1, 2 * erosion_px + 1), np.uint8)
    eroded_crop = cv2.erode(mask[r0:r1, c0:c1].astype(np.uint8), kernel).astype(bool)
    if not eroded_crop.any():
        return mask
    eroded = np.zeros_like(mask)
    eroded[r0:r1, c0:c1] = eroded_crop
    return eroded


def points_in_detection(
    in_view: PointsInView, detections: Detections2D, index: int, erosion_px: int
) -> np.ndarray:
    """(K,) indices into ``in_view`` of the above-ground points inside detection ``index``."""
    x1, y1, x2, y2 = detections.xyxy[index]
    column, row = in_view.pixel[:, 0], in_view.pixel[:, 1]
    in_box = in_view.above_ground & (column >= x1) & (column <= x2) & (row >= y1) & (row <= y2)
    candidates = np.flatnonzero(in_box)
    if detections.mask is None:
        return candidates
    mask = mask_pixels_of(detections, index, erosion_px)
    return candidates[mask[row[candidates], column[candidates]]]


def dominant_cluster(points_rect: np.ndarray, config: LiftingConfig) -> np.ndarray:
    """(N,) bool: the members of the object's cluster among (N, 3) rect points (all False when
    it finds only noise)."""
    labels, names, sizes = found_clusters(
        points_rect, config.cluster_eps_m, config.cluster_min_samples
    )
    if not len(names):
        return labels >= 0
    tied = names[sizes >= config.cluster_tie_ratio * sizes.max()]
    depths = [np.median(points_rect[labels == name, 2]) for name in tied]
    return labels == tied[int(np.argmin(depths))]


def center_correction_m(cluster_rect: np.ndarray, ray_xz: np.ndarray, prior: ClassPrior) -> float:
    """How far behind the centroid of the visible surface (K, 3) rect the box centre is
    expected along the (2,) unit horizontal viewing ray ``ray_xz`` (rect x, z): half of
    ``prior.mean_ray_depth_m`` minus the depth the cluster spans along it, never negative."""
    along = cluster_rect[:, [0, 2]] @ ray_xz
    span = float(along.max() - along.min())
    return max(0.0, (prior.mean_ray_depth_m - span) / 2)


def lift(
    in_view: PointsInView,
    detections: Detections2D,
    index: int,
    prior: ClassPrior,
    config: LiftingConfig,
) -> LiftedObject:
    """The 3D support of detection ``index`` (class size ``prior``) among the frame's points."""
    inside = points_in_detection(in_view, detections, index, config.mask_erosion_px)
    points = in_view.points_rect[inside]
    members = dominant_cluster(points, config)
    cluster = points[members]
    if len(cluster) < config.min_points:
        reason = (
            f"no 3D support: {len(cluster)} points < lifting_min_points {config.min_points}"
            f" ({len(points)} in the mask)"
        )
        return LiftedObject(cluster, len(points), None, 0.0, reason)
    centroid = cluster.mean(axis=0)
    ray = _horizontal_ray(centroid)
    correction = center_correction_m(cluster, ray, prior) if config.center_correction else 0.0
    center = centroid + correction * np.array([ray[0], 0.0, ray[1]])
    return LiftedObject(cluster, len(points), center, correction, "")


def _horizontal_ray(point_rect: np.ndarray) -> np.ndarray:
    """(2,) unit (x, z) direction from the sensor to a rect point."""
    xz = np.array([point_rect[0], point_rect[2]], np.float64)
    return xz / max(float(np.linalg.norm(xz)), 1e-9)
