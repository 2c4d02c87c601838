"""Range crop and pillarisation of a velo scan into the network's input tensors.

Mirrors the hard voxelisation of zhulf0804/PointPillars and mmdetection3d: pillars are numbered
in the order their first point appears in the scan, each keeps its first
``max_points_per_pillar`` points, and pillars beyond ``max_pillars`` are dropped.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fusion_core.sources.pointpillars.config import PointPillarsConfig

#: the per-point features of zhulf0804 (and of mmdetection3d before its pillar centre got a z
#: term), in the order they feed the pillar encoder. The first two are not x and y: the
#: reference code overwrites them with the offsets to the pillar centre (mmdetection3d issue
#: 1150), and trained weights expect that.
FEATURES_9 = (
    "x_to_pillar_center",
    "y_to_pillar_center",
    "z",
    "reflectance",
    "x_to_points_mean",
    "y_to_points_mean",
    "z_to_points_mean",
    "x_to_pillar_center",
    "y_to_pillar_center",
)
#: mmdetection3d's PillarFeatureNet with the z offset to the pillar centre (legacy mode, its
#: default): the third feature is overwritten too
FEATURES_10 = (
    "x_to_pillar_center",
    "y_to_pillar_center",
    "z_to_pillar_center",
    "reflectance",
    "x_to_points_mean",
    "y_to_points_mean",
    "z_to_points_mean",
    "x_to_pillar_center",
    "y_to_pillar_center",
    "z_to_pillar_center",
)
#: feature set by the pillar encoder's input width
FEATURE_SETS = {len(FEATURES_9): FEATURES_9, len(FEATURES_10): FEATURES_10}


@dataclass(frozen=True, slots=True)
class Pillars:
    """The non-empty pillars of one scan.

    ``features``: (P, max_points, F) float32 in the order of the feature set asked for (F = 9
    or 10 names, :data:`FEATURES_9` / :data:`FEATURES_10`), zero in unused slots.
    ``coords``: (P, 2) int64 (row, column) = (y index, x index) in the BEV grid.
    ``num_points``: (P,) int32 points per pillar (1..max_points).
    """

    features: np.ndarray
    coords: np.ndarray
    num_points: np.ndarray

    def __len__(self) -> int:
        return len(self.coords)


def crop_to_range(points_velo: np.ndarray, point_range: tuple[float, ...]) -> np.ndarray:
    """(N, 4) velo points -> the (M, 4) strictly inside the (x0, y0, z0, x1, y1, z1) range."""
    xyz = points_velo[:, :3]
    low, high = np.asarray(point_range[:3], np.float32), np.asarray(point_range[3:], np.float32)
    return points_velo[np.all((xyz > low) & (xyz < high), axis=1)]


def pillarise(
    points_velo: np.ndarray,
    config: PointPillarsConfig,
    feature_names: tuple[str, ...] = FEATURES_9,
) -> Pillars:
    """(N, 4) float32 velo points (x, y, z, reflectance) -> the scan's :class:`Pillars`.

    Points outside ``config.point_range_m`` are dropped first (the crop of zhulf0804's test.py).
    Then, as the hard voxeliser does, each point's voxel index along x, y and z is
    floor((p − range min) / voxel size) in float32, and a point whose index falls outside the
    grid on any axis is dropped: float32 rounding can put a point just inside the range's top
    in the voxel past the grid.
    """
    points = crop_to_range(np.asarray(points_velo, np.float32), config.point_range_m)
    origin = np.asarray(config.point_range_m[:3], np.float32)
    size = np.asarray(config.voxel_size_m, np.float32)
    cell = np.floor((points[:, :3] - origin) / size).astype(np.int64)  # (N, 3) (x, y, z) indices
    grid = config.voxel_counts  # (nx, ny, nz)
    inside = np.all((cell >= 0) & (cell < grid), axis=1)
    points, cell = points[inside], cell[inside]
    if len(points) == 0:
        shape = (0, config.max_points_per_pillar, len(feature_names))
        return Pillars(
            np.zeros(shape, np.float32), np.zeros((0, 2), np.int64), np.zeros(0, np.int32)
        )

    # group the points by cell, scan order inside each group
    key = cell[:, 1] * grid[0] + cell[:, 0]
    order = np.argsort(key, kind="stable")
    sorted_key = key[order]
    starts = np.flatnonzero(np.concatenate([[True], sorted_key[1:] != sorted_key[:-1]]))
    counts = np.diff(np.append(starts, len(key)))
    # pillars are numbered by their first point's place in the scan
    pillar_of_group = np.empty(len(starts), np.int64)
    pillar_of_group[np.argsort(order[starts], kind="stable")] = np.arange(len(starts))
    pillar = np.repeat(pillar_of_group, counts)
    slot = np.arange(len(order)) - np.repeat(starts, counts)

    n_pillars = min(len(starts), config.max_pillars)
    keep = (slot < config.max_points_per_pillar) & (pillar < n_pillars)
    order, pillar, slot = order[keep], pillar[keep], slot[keep]
    num_points = np.bincount(pillar, minlength=n_pillars).astype(np.int32)
    coords = np.empty((n_pillars, 2), np.int64)
    coords[pillar, 0], coords[pillar, 1] = cell[order, 1], cell[order, 0]

    features = np.zeros((n_pillars, config.max_points_per_pillar, len(feature_names)), np.float32)
    columns = point_feature_columns(points[order], pillar, coords, num_points, config)
    features[pillar, slot] = np.stack([columns[name] for name in feature_names], axis=1)
    return Pillars(features, coords, num_points)


def point_feature_columns(
    points: np.ndarray,
    pillar: np.ndarray,
    coords: np.ndarray,
    num_points: np.ndarray,
    config: PointPillarsConfig,
) -> dict[str, np.ndarray]:
    """(K, 4) points kept in pillars -> each named feature as a (K,) float32 column.

    ``pillar`` (K,) is each point's pillar, ``coords`` (P, 2) the pillars' (row, column) and
    ``num_points`` (P,) their point counts; the means are over each pillar's kept points.
    """
    mean = (
        np.stack([np.bincount(pillar, points[:, k], len(num_points)) for k in range(3)], axis=1)
        / num_points[:, None]
    )
    size_x, size_y, size_z = config.voxel_size_m
    x0, y0, z0 = config.point_range_m[:3]
    center = (
        coords[pillar, 1] * size_x + (size_x / 2 + x0),
        coords[pillar, 0] * size_y + (size_y / 2 + y0),
        np.full(len(points), size_z / 2 + z0),  # one pillar spans the whole z range
    )
    columns = {"z": points[:, 2], "reflectance": points[:, 3]}
    for k, axis in enumerate("xyz"):
        columns[f"{axis}_to_pillar_center"] = points[:, k] - center[k].astype(np.float32)
        columns[f"{axis}_to_points_mean"] = points[:, k] - mean[pillar, k].astype(np.float32)
    return columns
