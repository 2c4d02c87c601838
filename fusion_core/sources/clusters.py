"""A weight-free LiDAR detector: ground removal, BEV clustering, box fitting, size rules.

Spec ``clusters`` (defaults) or ``clusters:CONFIG.toml`` (fields of :class:`ClustersConfig`;
class size ranges under ``[classes.Car]`` etc.). It works in the rect frame on the points the
camera sees (``frame.projected``, cached per frame), so its boxes need no conversion:

1. crop to the camera's field of view and ``min_depth_m``..``max_depth_m``;
2. fit the ground plane by RANSAC (seeded near the expected camera height), refine it by least
   squares on its inliers; keep points between ``ground_clearance_m`` and ``max_height_m`` above
   it;
3. cluster them by 8-connected components of an occupancy grid in BEV (x, z); a cluster larger
   than every class (two parked cars touching, a car against a hedge) is clustered again on a
   finer grid, down to the last of ``grid_cells_m``; a cluster with more than
   ``max_tall_fraction`` of its points in grid cells that also hold points just above
   ``max_height_m`` is part of a taller structure (trunk, pole, wall, truck) and is dropped;
4. fit a rectangle to each cluster's BEV points by the search-based L-shape fit (closeness
   criterion of Zhang et al., "Efficient L-shape fitting for vehicle detection using laser
   scanners", 2017), classify it by the size rules of :class:`ClassShape`, and for non-cars take
   the yaw of the points' principal axis instead;
5. complete each box to at least the class's typical size, growing it away from the sensor (the
   faces the LiDAR sees are the near ones), and stand it on the ground plane.

The score is how well the observed extents and height fall in the class's ranges (each excess
beyond a range costs a Gaussian factor of width ``size_tolerance_m``), times a point-count factor
``n / (n + points_half_score)``, times a ground-contact factor (the cluster's lowest point must be
within one beam spacing of the lowest height a beam can hit at its range). Yaw is ambiguous by
π; the heading chosen points away from the sensor.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import ndimage

from fusion_core.geometry import alpha_from_rotation_y, project_boxes_to_image
from fusion_core.model import Boxes3D, Frame
from fusion_core.pointcloud import (
    GroundFit,
    complete_extents,
    fit_axes_pca,
    fit_ground_plane,
    fit_rectangle_lshape,
)
from fusion_core.settings import (
    COUNT,
    INCREASING,
    NON_NEGATIVE,
    POSITIVE,
    UNIT_INTERVAL,
    Range,
    load_toml,
    setting,
)


@dataclass(frozen=True, slots=True)
class ClassShape:
    """Plausible observed extents of one class, metres.

    ``height_m``: (min, max) height above the ground. ``long_side_m`` / ``short_side_m``: (min,
    max) of the longer / shorter side of the observed BEV rectangle (the LiDAR sees only the near
    faces, so the minima are what any view of the object shows). ``typical_hwl_m``: the size a box
    is completed to where the observation is smaller (the KITTI PointPillars anchor sizes).
    """

    height_m: tuple[float, float] = setting(bounds=NON_NEGATIVE, check=INCREASING)
    long_side_m: tuple[float, float] = setting(bounds=NON_NEGATIVE, check=INCREASING)
    short_side_m: tuple[float, float] = setting(bounds=NON_NEGATIVE, check=INCREASING)
    typical_hwl_m: tuple[float, float, float] = setting(bounds=POSITIVE)


def _default_classes() -> dict[str, ClassShape]:
    # Passenger cars are 1.4-1.9 m wide, 3.5-5.2 m long, 1.4-1.9 m tall (vans and trucks are
    # other KITTI classes; at 40 m the beams are 0.3 m apart, so the top seen may be that much
    # lower); any view shows at least the rear or a side (>= 1.2 m). Walking people are 1.2-2.0 m
    # tall (shorter: bollards, posts, bushes) with a footprint of 0.3-1 m; a bicycle is 1.5-1.9 m
    # long, under 0.8 m wide, and with its rider at least 1.4 m tall (a parked one is ~1 m).
    return {
        "Car": ClassShape((1.1, 1.9), (1.2, 5.5), (0.0, 2.2), (1.56, 1.6, 3.9)),
        "Pedestrian": ClassShape((1.2, 2.0), (0.3, 1.1), (0.0, 0.9), (1.73, 0.6, 0.8)),
        "Cyclist": ClassShape((1.4, 2.0), (1.2, 2.1), (0.0, 0.9), (1.73, 0.6, 1.76)),
    }


@dataclass(frozen=True, slots=True)
class ClustersConfig:
    """Thresholds of the clusters detector; distances in metres, angles in degrees.

    Each field declares its range (:func:`~fusion_core.settings.setting`). Some bound what a
    value may cost in memory: ``ransac_iterations`` at most 1000 (3-point samples hit a plane
    holding 20 % of the points with probability 1 - 0.992^1000 > 0.9996), ``grid_cells_m`` at
    least 1 cm (finer than the LiDAR's ranging noise; a 100 m scene is then 10^8 cells), the yaw
    steps at least 0.1° (finer than any box fitted to LiDAR points) and ``max_fit_points`` at
    most 5000, so that the L-shape search holds at most 1800 angles × 5000 points.
    """

    min_depth_m: float = setting(1.0, NON_NEGATIVE)
    max_depth_m: float = setting(50.0, POSITIVE)
    # rect origin above the road (KITTI setup), seeds RANSAC
    camera_height_m: float = setting(1.65, POSITIVE)
    # RANSAC samples points within this of the expected road
    ground_seed_band_m: float = setting(0.6, POSITIVE)
    ground_inlier_m: float = setting(0.15, POSITIVE)
    ground_max_tilt_deg: float = setting(10.0, Range(0, 90))
    ransac_iterations: int = setting(64, Range(1, 1000))
    ransac_sample_points: int = setting(4000, Range(3))
    # points lower than this above the plane are ground
    ground_clearance_m: float = setting(0.25, NON_NEGATIVE)
    # points higher are not clustered (canopies, overhangs) ...
    max_height_m: float = setting(2.5, POSITIVE)
    # ... but points up to this much higher mark taller structures
    tall_band_m: float = setting(1.0, NON_NEGATIVE)
    # clusters with more of their points under them (in cells of grid_cells_m[0]) are dropped
    max_tall_fraction: float = setting(0.2, UNIT_INTERVAL)
    # coarse to fine; see split_clusters
    grid_cells_m: tuple[float, ...] = setting((0.3, 0.15, 0.1), Range(0.01), non_empty=True)
    min_points: int = setting(8, COUNT)  # smaller clusters are dropped
    # vertical angle between LiDAR beams (HDL-64E: 26.9° / 64)
    beam_spacing_deg: float = setting(0.4, Range(0, 45))
    # rectangle fitting uses at most this many points per cluster
    max_fit_points: int = setting(400, Range(2, 5000))
    # L-shape search: every this many degrees, ...
    coarse_yaw_step_deg: float = setting(5.0, Range(0.1, 90))
    yaw_step_deg: float = setting(1.0, Range(0.1, 90))  # ... then every this many around the best
    closeness_floor_m: float = setting(0.01, POSITIVE)  # d0 of the closeness criterion
    coarse_closeness_floor_m: float = setting(0.1, POSITIVE)  # d0 of the coarse search
    # width of the Gaussian penalty beyond a size range
    size_tolerance_m: float = setting(0.1, POSITIVE)
    # point count at which the count factor is 0.5
    points_half_score: float = setting(30.0, NON_NEGATIVE)
    min_score: float = setting(0.1, UNIT_INTERVAL)  # boxes scoring less are dropped
    # of RANSAC's random samples: the same scan gives the same boxes
    seed: int = setting(0, NON_NEGATIVE)
    classes: dict[str, ClassShape] = setting(default_factory=_default_classes, non_empty=True)

    @classmethod
    def from_toml(cls, path: str | Path) -> ClustersConfig:
        """Defaults overridden by a TOML file's top-level keys and ``[classes.NAME]`` tables.

        A table for a known class overrides some of its ranges; a new class needs all four.
        Unknown keys, values of the wrong type or out of range raise :class:`ConfigError`
        naming the file and the key.
        """
        return load_toml(path, cls, "clusters config")

    @property
    def ground(self) -> GroundFit:
        """The RANSAC ground fit these settings ask for."""
        return GroundFit(
            camera_height_m=self.camera_height_m,
            seed_band_m=self.ground_seed_band_m,
            inlier_m=self.ground_inlier_m,
            max_tilt_deg=self.ground_max_tilt_deg,
            iterations=self.ransac_iterations,
            sample_points=self.ransac_sample_points,
            seed=self.seed,
        )


def cluster_bev(points_xz: np.ndarray, cell_m: float) -> np.ndarray:
    """(N,) cluster label per (N, 2) BEV point: 8-connected occupied cells of a square grid."""
    if len(points_xz) == 0:
        return np.zeros(0, np.int64)
    cells = np.floor((points_xz - points_xz.min(axis=0)) / cell_m).astype(np.int64)
    grid = np.zeros(cells.max(axis=0) + 1, bool)
    grid[cells[:, 0], cells[:, 1]] = True
    labels, _ = ndimage.label(grid, structure=np.ones((3, 3), bool))
    return labels[cells[:, 0], cells[:, 1]] - 1


def _range_fit(value: float, bounds: tuple[float, float], tolerance: float) -> float:
    excess = max(bounds[0] - value, value - bounds[1], 0.0)
    return float(np.exp(-((excess / tolerance) ** 2)))


def classify(
    long_m: float, short_m: float, height_m: float, n_points: int, config: ClustersConfig
) -> tuple[str, float]:
    """(class name, score) of the class whose size ranges best fit a cluster's observed sides
    and height (metres), the fit times the point-count factor."""
    count = n_points / (n_points + config.points_half_score)
    tol = config.size_tolerance_m
    fits = {
        name: count
        * _range_fit(height_m, shape.height_m, tol)
        * _range_fit(long_m, shape.long_side_m, tol)
        * _range_fit(short_m, shape.short_side_m, tol)
        for name, shape in config.classes.items()
    }
    name = max(fits, key=fits.get)
    return name, fits[name]


def _fit_box(points_rect: np.ndarray, heights: np.ndarray, ground_y: np.ndarray, config):
    """One cluster's box ``(class, score, [x, y, z, h, w, l, ry])``, or None if no class fits.

    ``points_rect`` (N, 3), their ``heights`` (N,) above the ground and ``ground_y`` (N,), the
    rect y of the ground under them.
    """
    xz = _fit_points(points_rect, config)
    axes, extent = fit_rectangle_lshape(
        xz,
        coarse_step_deg=config.coarse_yaw_step_deg,
        step_deg=config.yaw_step_deg,
        coarse_floor_m=config.coarse_closeness_floor_m,
        floor_m=config.closeness_floor_m,
    )
    sides = extent[:, 1] - extent[:, 0]
    height = float(heights.max())
    name, score = classify(sides.max(), sides.min(), height, len(points_rect), config)
    score *= _ground_contact(points_rect, heights, config)
    if score < config.min_score:
        return None
    if name == "Car":
        length_axis = _car_length_axis(axes, extent, config.classes["Car"])
    else:
        axes, extent = fit_axes_pca(xz)
        length_axis = 0
    order = [length_axis, 1 - length_axis]
    axes, extent = axes[order], extent[order]
    _, typical_w, typical_l = config.classes[name].typical_hwl_m
    extent = complete_extents(extent, (typical_l, typical_w))
    centre_xz = axes.T @ extent.mean(axis=1)
    length_dir = axes[0] if axes[0] @ centre_xz >= 0 else -axes[0]  # heading away from the sensor
    rotation_y = float(np.arctan2(-length_dir[1], length_dir[0]))
    bottom_y = float(np.median(ground_y))
    l_m, w_m = extent[:, 1] - extent[:, 0]
    return name, score, [centre_xz[0], bottom_y, centre_xz[1], height, w_m, l_m, rotation_y]


def _ground_contact(points_rect: np.ndarray, heights: np.ndarray, config: ClustersConfig) -> float:
    """Score factor in (0, 1]: 1 when the cluster reaches down to the lowest height a beam can hit.

    An object standing on the road shows points down to ``ground_clearance_m`` plus at most one
    beam spacing at its range; a cluster that floats higher is an overhang or a fragment.
    """
    lowest = float(heights.min())
    range_m = float(np.linalg.norm(points_rect[:, [0, 2]].mean(axis=0)))
    reach = config.ground_clearance_m + range_m * np.tan(np.radians(config.beam_spacing_deg))
    return _range_fit(lowest, (0.0, reach), config.size_tolerance_m)


def _fit_points(points_rect: np.ndarray, config: ClustersConfig) -> np.ndarray:
    """(M, 2) BEV points of a cluster for rectangle fitting, evenly thinned to max_fit_points."""
    xz = points_rect[:, [0, 2]]
    if len(xz) > config.max_fit_points:
        xz = xz[np.linspace(0, len(xz) - 1, config.max_fit_points).astype(np.int64)]
    return xz


def _larger_than_every_class(points_rect: np.ndarray, config: ClustersConfig) -> bool:
    _, extent = fit_axes_pca(_fit_points(points_rect, config))
    sides = np.sort(extent[:, 1] - extent[:, 0])
    slack = 2 * config.size_tolerance_m
    return all(
        sides[1] > shape.long_side_m[1] + slack or sides[0] > shape.short_side_m[1] + slack
        for shape in config.classes.values()
    )


def split_clusters(points_rect: np.ndarray, config: ClustersConfig, level: int = 0) -> list:
    """Index arrays of the clusters of (N, 3) rect points, at least ``min_points`` each.

    Clusters at ``grid_cells_m[level]``; a cluster larger than every class is split on the next,
    finer grid.
    """
    labels = cluster_bev(points_rect[:, [0, 2]], config.grid_cells_m[level])
    order = np.argsort(labels, kind="stable")
    starts = np.flatnonzero(np.diff(labels[order], prepend=-1))
    clusters = []
    for members in np.split(order, starts[1:]):
        if len(members) < config.min_points:
            continue
        finer = level + 1 < len(config.grid_cells_m)
        if finer and _larger_than_every_class(points_rect[members], config):
            clusters += [
                members[sub] for sub in split_clusters(points_rect[members], config, level + 1)
            ]
        else:
            clusters.append(members)
    return clusters


def _car_length_axis(axes: np.ndarray, extent: np.ndarray, car: ClassShape) -> int:
    """Which fitted axis (0 or 1) is the car's length.

    A side longer than any car's width is the length; otherwise (only the rear or the front is
    seen) the length runs along the line of sight.
    """
    sides = extent[:, 1] - extent[:, 0]
    if sides.max() > car.short_side_m[1]:
        return int(np.argmax(sides))
    centre = axes.T @ extent.mean(axis=1)
    sight = centre / max(np.linalg.norm(centre), 1e-9)
    return int(np.argmax(np.abs(axes @ sight)))


def detect_clusters(points_rect: np.ndarray, config: ClustersConfig) -> list[tuple]:
    """Boxes ``(class, score, [x, y, z, h, w, l, ry])`` in rect from (N, 3) rect points in view."""
    depth = points_rect[:, 2]
    points_rect = points_rect[(depth >= config.min_depth_m) & (depth <= config.max_depth_m)]
    if len(points_rect) == 0:
        return []
    plane = fit_ground_plane(points_rect, config.ground)
    heights = plane.height(points_rect)
    ground_y = plane.ground_y(points_rect[:, 0], points_rect[:, 2])
    above = (heights > config.ground_clearance_m) & (heights < config.max_height_m)
    tall = (heights >= config.max_height_m) & (heights < config.max_height_m + config.tall_band_m)
    cell_m = config.grid_cells_m[0]
    under_tall = np.isin(
        _cell_keys(points_rect[above], cell_m), _cell_keys(points_rect[tall], cell_m)
    )
    points_rect, heights, ground_y = points_rect[above], heights[above], ground_y[above]
    lowest_class_m = min(shape.height_m[0] for shape in config.classes.values())
    boxes = []
    for members in split_clusters(points_rect, config):
        if heights[members].max() < lowest_class_m - 2 * config.size_tolerance_m:
            continue
        if under_tall[members].mean() > config.max_tall_fraction:
            continue
        box = _fit_box(points_rect[members], heights[members], ground_y[members], config)
        if box is not None:
            boxes.append(box)
    return boxes


def _cell_keys(points_rect: np.ndarray, cell_m: float) -> np.ndarray:
    """(N,) int64 key of each rect point's BEV grid cell (x, z), comparable across point sets."""
    cells = np.floor(points_rect[:, [0, 2]] / cell_m).astype(np.int64)
    return cells[:, 0] * 1_000_003 + cells[:, 1]


class ClustersSource:
    """``source(frame) -> Boxes3D`` (rect frame, with box2d and alpha) of the clusters detector."""

    def __init__(self, config: ClustersConfig | None = None):
        self.config = config or ClustersConfig()

    def __call__(self, frame: Frame) -> Boxes3D:
        found = detect_clusters(frame.projected.points_rect, self.config)
        if not found:
            return Boxes3D.empty()
        names, scores, arrays = zip(*found, strict=True)
        array7 = np.asarray(arrays, np.float64)
        location = array7[:, :3]
        return Boxes3D.create(
            names,
            location,
            array7[:, 3:6],
            array7[:, 6],
            score=np.asarray(scores),
            box2d=project_boxes_to_image(array7, frame.calib.P2, frame.image_shape),
            alpha=alpha_from_rotation_y(array7[:, 6], location),
        )


def from_spec(argument: str | None) -> ClustersSource:
    """The source of spec ``clusters`` (defaults) or ``clusters:CONFIG.toml``."""
    return ClustersSource(ClustersConfig.from_toml(argument) if argument else None)
