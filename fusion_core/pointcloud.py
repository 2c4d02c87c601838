"""Geometry of LiDAR point sets, shared by the fusion and the clusters detector.

Rect frame throughout (x right, y down, z forward, metres); the bird's-eye plane is (x, z).

* the ground: :class:`GroundPlane` and its RANSAC fit, :func:`fit_ground_plane`, whose settings
  are a :class:`GroundFit`;
* the axes of a BEV footprint: :func:`fit_axes_pca` (principal axes) and
  :func:`fit_rectangle_lshape` (the edges of the best rectangle by closeness) and
  :func:`fit_rectangle_least_squares` (by squared distance), each with the points'
  :func:`extents_along` them;
* :func:`complete_extents`: a partly seen object's extents grown to its size away from the
  sensor.

This layer sits below ``fusion/`` and ``sources/``; it imports neither.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, slots=True)
class GroundPlane:
    """``normal · p + offset`` is the height of rect point p above the ground (normal points up)."""

    normal: np.ndarray  # (3,) unit, rect frame, normal[1] < 0
    offset: float

    @classmethod
    def level(cls, camera_height_m: float) -> GroundPlane:
        """The road as a level plane ``camera_height_m`` below the rect origin (the camera)."""
        return cls(np.array([0.0, -1.0, 0.0]), camera_height_m)

    def height(self, points_rect: np.ndarray) -> np.ndarray:
        """(N,) height above the ground of (N, 3) rect points, metres."""
        return points_rect @ self.normal + self.offset

    def ground_y(self, x: np.ndarray, z: np.ndarray) -> np.ndarray:
        """(N,) rect y of the ground below BEV points (x, z)."""
        nx, ny, nz = self.normal
        return -(nx * x + nz * z + self.offset) / ny


@dataclass(frozen=True, slots=True, kw_only=True)
class GroundFit:
    """Settings of :func:`fit_ground_plane`; distances in metres, angles in degrees.

    ``seed_band_m``: plane hypotheses are drawn from the points whose rect y lies within this of
    ``camera_height_m`` (the expected road, below the camera at the rect origin).
    ``inlier_m``: a point this close to a hypothesis supports it. ``sample_points``: hypotheses
    are scored on at most this many of the points in the band. ``max_tilt_deg``: hypotheses
    tilted more than this from level do not count. ``iterations``: hypotheses drawn.
    ``seed``: of the random draws, so that the same scan gives the same plane.
    """

    seed_band_m: float
    inlier_m: float
    sample_points: int
    camera_height_m: float = 1.65  # the KITTI colour camera above the road
    max_tilt_deg: float = 10.0
    iterations: int = 64
    seed: int = 0


def fit_ground_plane(points_rect: np.ndarray, fit: GroundFit) -> GroundPlane:
    """RANSAC plane through (N, 3) rect points near the expected road, refined by least squares.

    The level plane ``fit.camera_height_m`` below the camera where no upright plane is found.
    """
    seed_band = np.abs(points_rect[:, 1] - fit.camera_height_m) < fit.seed_band_m
    candidates = points_rect[seed_band] if seed_band.sum() >= 3 else points_rect
    rng = np.random.default_rng(fit.seed)
    if len(candidates) > fit.sample_points:
        candidates = candidates[rng.choice(len(candidates), fit.sample_points, False)]
    if len(candidates) < 3:
        return GroundPlane.level(fit.camera_height_m)
    triples = candidates[rng.integers(0, len(candidates), (fit.iterations, 3))]
    normals = np.cross(triples[:, 1] - triples[:, 0], triples[:, 2] - triples[:, 0])
    length = np.linalg.norm(normals, axis=1)
    normals = normals / np.where(length > 0, length, 1)[:, None]
    normals *= -np.sign(normals[:, 1:2] + 1e-12)  # point up (rect -y)
    upright = -normals[:, 1] > np.cos(np.radians(fit.max_tilt_deg))
    offsets = -np.einsum("kj,kj->k", normals, triples[:, 0])
    residual = np.abs(candidates @ normals.T + offsets)
    inliers = ((residual < fit.inlier_m) & upright & (length > 0)).sum(axis=0)
    best = int(np.argmax(inliers))
    on_plane = candidates[residual[:, best] < fit.inlier_m]
    if len(on_plane) < 3 or not upright[best]:
        return GroundPlane.level(fit.camera_height_m)
    centroid = on_plane.mean(axis=0)
    normal = np.linalg.svd(on_plane - centroid, full_matrices=False)[2][2]
    normal = normal * -np.sign(normal[1])
    return GroundPlane(normal, float(-normal @ centroid))


def extents_along(points_xz: np.ndarray, axes: np.ndarray) -> np.ndarray:
    """(2, 2) rows (min, max) of (N, 2) BEV points' coordinates along the (2, 2) unit ``axes``
    (one per row)."""
    coords = points_xz @ axes.T
    return np.stack([coords.min(axis=0), coords.max(axis=0)], axis=1)


def fit_axes_pca(points_xz: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Principal axes (2, 2) of (N, 2) BEV points (major first, one per row) and their (2, 2)
    :func:`extents_along` them."""
    centred = points_xz - points_xz.mean(axis=0)
    _, vectors = np.linalg.eigh(centred.T @ centred)
    axes = vectors[:, ::-1].T
    return axes, extents_along(points_xz, axes)


def fit_rectangle_lshape(
    points_xz: np.ndarray,
    *,
    coarse_step_deg: float,
    step_deg: float,
    coarse_floor_m: float,
    floor_m: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Best rectangle of (N, 2) BEV points by the closeness criterion of the search-based
    L-shape fit (Zhang et al., "Efficient L-shape fitting for vehicle detection using laser
    scanners", 2017).

    Searches edge angles in [0°, 90°) every ``coarse_step_deg`` with the smoother
    ``coarse_floor_m`` (the criterion's d0: a sharp criterion can fall between coarse angles),
    then every ``step_deg`` around the best coarse angle with ``floor_m``. Returns ``axes``
    (2, 2), the rectangle's two unit edge directions as rows, and the points' (2, 2)
    :func:`extents_along` them.
    """
    coarse = np.arange(0.0, 90.0, coarse_step_deg)
    best = coarse[np.argmax(_closeness(points_xz, coarse, coarse_floor_m))]
    fine = best + np.arange(-coarse_step_deg, coarse_step_deg + 1e-9, step_deg)
    return _rectangle_at(points_xz, fine[np.argmax(_closeness(points_xz, fine, floor_m))])


def fit_rectangle_least_squares(
    points_xz: np.ndarray, *, step_deg: float
) -> tuple[np.ndarray, np.ndarray]:
    """The rectangle of (N, 2) BEV points whose edges they lie nearest in the least-squares
    sense: each point's squared distance to the nearest edge of the points' bounding rectangle,
    summed (each visible side counts by its points), least over edge angles in [0°, 90°) every
    ``step_deg``. Returns ``axes`` (2, 2), the rectangle's unit edge directions as rows, and the
    points' (2, 2) :func:`extents_along` them."""
    angles = np.arange(0.0, 90.0, step_deg)
    return _rectangle_at(
        points_xz, angles[np.argmin((_edge_distances(points_xz, angles) ** 2).sum(axis=1))]
    )


def _rectangle_at(points_xz: np.ndarray, angle_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """The (2, 2) unit edge directions (rows) of a rectangle whose first edge is at
    ``angle_deg``, and the (N, 2) points' (2, 2) :func:`extents_along` them."""
    angle = np.radians(angle_deg)
    axes = np.array([[np.cos(angle), np.sin(angle)], [-np.sin(angle), np.cos(angle)]])
    return axes, extents_along(points_xz, axes)


def _closeness(points_xz: np.ndarray, angles_deg: np.ndarray, floor_m: float) -> np.ndarray:
    """(A,) closeness of (N, 2) points to the edges of their bounding rectangle at each angle."""
    distance = _edge_distances(points_xz, angles_deg)
    return (1.0 / np.maximum(distance, floor_m)).sum(axis=1)


def _edge_distances(points_xz: np.ndarray, angles_deg: np.ndarray) -> np.ndarray:
    """(A, N) distance of each of (N, 2) points to the nearest edge of their bounding rectangle
    with its edges at each of the (A,) angles."""
    angles = np.radians(angles_deg)
    c1 = np.outer(np.cos(angles), points_xz[:, 0]) + np.outer(np.sin(angles), points_xz[:, 1])
    c2 = np.outer(-np.sin(angles), points_xz[:, 0]) + np.outer(np.cos(angles), points_xz[:, 1])
    d1 = np.minimum(c1.max(1, keepdims=True) - c1, c1 - c1.min(1, keepdims=True))
    d2 = np.minimum(c2.max(1, keepdims=True) - c2, c2 - c2.min(1, keepdims=True))
    return np.minimum(d1, d2)


def complete_extents(extent: np.ndarray, sizes) -> np.ndarray:
    """(2, 2) rows (min, max) of an object's extent along each of its box axes, each grown to
    the size in ``sizes`` (2,) away from the sensor at coordinate 0; (N, 2, 2) for (N, 2)
    sizes.

    The LiDAR sees the faces turned to it, so the face the points lie on is the near one and
    the box grows beyond the far end; where the sensor looks along the face (the extent
    straddles 0) it grows equally both ways; an extent already as long as the size is kept.
    """
    low, high = np.asarray(extent, np.float64).T
    grow = np.maximum(np.asarray(sizes, np.float64) - (high - low), 0.0)
    # the share of the growth that goes below the extent: none beyond a near face on the low
    # side, all of it beyond one on the high side, half where the extent straddles 0
    below = np.where(low > 0, 0.0, np.where(high < 0, 1.0, 0.5))
    return np.stack([low - grow * below, high + grow * (1.0 - below)], axis=-1)
