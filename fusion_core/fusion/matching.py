"""Step 3, matching: lifted camera objects ↔ LiDAR boxes by the distance of their 3D centres.

Only class-compatible pairs (equal classes, or a pair of ``compatible_classes``) within
``match_distance_m`` can match; among them the one-to-one assignment of least total distance
is found by the Hungarian method (``scipy.optimize.linear_sum_assignment``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from fusion_core.config import MatchingConfig


@dataclass(frozen=True, slots=True)
class Match:
    """Camera row ``camera`` and LiDAR row ``lidar`` (indices into the inputs), ``distance_m``
    apart."""

    camera: int
    lidar: int
    distance_m: float


def compatible(
    camera_classes: np.ndarray, lidar_classes: np.ndarray, config: MatchingConfig
) -> np.ndarray:
    """(N, M) bool: camera class n may be matched with LiDAR class m."""
    camera_classes = np.asarray(camera_classes, str)[:, None]
    lidar_classes = np.asarray(lidar_classes, str)[None, :]
    allowed = camera_classes == lidar_classes
    for camera_class, lidar_class in config.compatible_classes:
        allowed |= (camera_classes == camera_class) & (lidar_classes == lidar_class)
    return allowed


def center_distances(
    camera_centers: np.ndarray,
    camera_classes: np.ndarray,
    lidar_centers: np.ndarray,
    lidar_classes: np.ndarray,
    config: MatchingConfig,
) -> np.ndarray:
    """(N, M) Euclidean distance between (N, 3) and (M, 3) rect centres, metres; inf where the
    classes are not compatible."""
    camera_centers = np.asarray(camera_centers, np.float64).reshape(-1, 3)
    lidar_centers = np.asarray(lidar_centers, np.float64).reshape(-1, 3)
    distance = np.linalg.norm(camera_centers[:, None, :] - lidar_centers[None, :, :], axis=2)
    return np.where(compatible(camera_classes, lidar_classes, config), distance, np.inf)


def assign(distances: np.ndarray, max_distance_m: float) -> list[tuple[int, int, float]]:
    """One-to-one (row, column, distance) pairs of an (N, M) distance matrix, each ≤
    ``max_distance_m``, of least total distance among the assignments with the most pairs."""
    feasible = distances <= max_distance_m
    if not feasible.any():
        return []
    # An infeasible pair costs more than any set of feasible ones, so the solver never trades a
    # match for a shorter total.
    penalty = max_distance_m * (min(distances.shape) + 1) + 1.0
    cost = np.where(feasible, distances, penalty)
    rows, columns = linear_sum_assignment(cost)
    keep = feasible[rows, columns]
    kept = zip(rows[keep], columns[keep], strict=True)
    return [(int(r), int(c), float(distances[r, c])) for r, c in kept]


def match_objects(
    camera_rows: np.ndarray,
    camera_centers: np.ndarray,
    camera_classes: np.ndarray,
    lidar_rows: np.ndarray,
    lidar_centers: np.ndarray,
    lidar_classes: np.ndarray,
    config: MatchingConfig,
) -> tuple[list[Match], np.ndarray]:
    """The matches of N lifted camera objects (input rows ``camera_rows``, (N, 3) centres) with
    M LiDAR boxes (input rows ``lidar_rows``, (M, 3) centres), and the (N, M) distances."""
    distances = center_distances(
        camera_centers, camera_classes, lidar_centers, lidar_classes, config
    )
    pairs = assign(distances, config.match_distance_m)
    matches = [Match(int(camera_rows[r]), int(lidar_rows[c]), d) for r, c, d in pairs]
    return matches, distances
