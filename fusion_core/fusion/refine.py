"""Step 5, refinement: re-fit each fused box to its own LiDAR points.

The points above the ground inside the box enlarged by ``box_margin_m`` are gathered; DBSCAN
keeps the largest cluster (strays and neighbours drop out); the principal axis of its
bird's-eye footprint (PCA) gives the yaw, its 180° ambiguity resolved by the box's own heading
(the LiDAR detector's, when there is one); the box, its size kept, is then moved as little as
makes it hold its points (a detector's box that already does is the better estimate of where
the unseen faces are). Each change is kept only within the trust limits of
:class:`~fusion_core.config.RefinementConfig`; refinement is skipped, with the reason recorded,
when too few points are found.
"""

from __future__ import annotations

import numpy as np

from fusion_core.config import RefinementConfig
from fusion_core.fusion.clustering import found_clusters
from fusion_core.geometry import points_in_boxes_rect, wrap_angle
from fusion_core.model import Refinement
from fusion_core.pointcloud import complete_extents, extents_along, fit_axes_pca


def principal_yaw(
    points_xz: np.ndarray, width_m: float, reference: float | None = None
) -> tuple[float, float]:
    """``(rotation_y, elongation)`` of a box whose (N, 2) BEV footprint points are given.

    The principal axis is either the box's length or (only the rear or the front seen) its
    width. With a ``reference`` heading, the one of the two that brings the yaw closer to it
    (modulo π) is taken; without one, the principal axis is the length when the points spread
    along it further than 1.25 × ``width_m`` (no rear is seen wider than the car, mirrors and
    range noise allowed for). ``elongation``: major / minor standard deviation of the points
    (≥ 1). The yaw is defined modulo π; see :func:`resolve_heading`.
    """
    axes, extent = fit_axes_pca(points_xz)
    centred = (points_xz - points_xz.mean(axis=0)) @ axes.T
    spread = centred.std(axis=0)
    elongation = float(spread[0] / max(spread[1], 1e-6))
    along_major = float(np.arctan2(-axes[0, 1], axes[0, 0]))
    across_major = along_major + np.pi / 2
    if reference is None:
        major_is_length = extent[0, 1] - extent[0, 0] > 1.25 * width_m
    else:
        major_is_length = abs(_modulo_pi(along_major - reference)) <= abs(
            _modulo_pi(across_major - reference)
        )
    return (along_major if major_is_length else float(wrap_angle(across_major))), elongation


def _modulo_pi(angle: float) -> float:
    """``angle`` folded into [-π/2, π/2)."""
    return float((angle + np.pi / 2) % np.pi - np.pi / 2)


def resolve_heading(yaw: float, reference: float) -> float:
    """``yaw`` or ``yaw + π``, whichever is closer to ``reference`` (radians), in [-π, π)."""
    flipped = float(wrap_angle(yaw + np.pi))
    yaw = float(wrap_angle(yaw))
    return (
        yaw if abs(wrap_angle(yaw - reference)) <= abs(wrap_angle(flipped - reference)) else flipped
    )


def fit_center_bev(
    points_xz: np.ndarray, yaw: float, width_m: float, length_m: float
) -> np.ndarray:
    """(2,) BEV (x, z) centre of a ``length_m`` × ``width_m`` box at ``yaw`` over (N, 2) points
    of an object seen by the sensor at the origin: the points' extent along each box axis
    completed to the size away from the sensor (:func:`~fusion_core.pointcloud.complete_extents`,
    the clusters detector's rule too)."""
    axes = _box_axes(yaw)
    extent = extents_along(points_xz, axes)
    return axes.T @ complete_extents(extent, (length_m, width_m)).mean(axis=1)


def contain_points_bev(
    points_xz: np.ndarray, box7: np.ndarray, yaw: float, tail: float = 0.02
) -> np.ndarray:
    """(2,) BEV centre of the (7,) box turned to ``yaw``, moved as little as makes it hold the
    (N, 2) points along each axis (their ``tail`` .. 1 − ``tail`` quantiles, so a stray point
    does not drag it; centred on them where they span more than the box)."""
    axes = _box_axes(yaw)
    coords = points_xz @ axes.T
    low, high = np.quantile(coords, [tail, 1 - tail], axis=0)
    current = axes @ box7[[0, 2]]
    half = np.array([box7[5], box7[4]]) / 2  # along the length, along the width
    fits = high - low <= 2 * half
    centre = np.where(fits, np.clip(current, high - half, low + half), (low + high) / 2)
    return axes.T @ centre


def _box_axes(yaw: float) -> np.ndarray:
    """(2, 2) rows: the length and width axes in BEV (x, z) of a box at ``yaw``."""
    return np.array([[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]])


def largest_cluster(points_rect: np.ndarray, eps_m: float, min_samples: int) -> np.ndarray:
    """(N,) bool members of DBSCAN's largest cluster among (N, 3) rect points."""
    labels, names, sizes = found_clusters(points_rect, eps_m, min_samples)
    if not len(names):
        return labels >= 0
    return labels == names[int(np.argmax(sizes))]


def grown_box(box7: np.ndarray, margin_m: float) -> np.ndarray:
    """The (7,) rect box grown by ``margin_m`` on every side (its bottom lowered as much)."""
    grown = np.asarray(box7, np.float64).copy()
    grown[1] += margin_m
    grown[3:6] += 2 * margin_m
    return grown


def points_near_box(object_points: np.ndarray, box7: np.ndarray, margin_m: float) -> np.ndarray:
    """(K, 3) of the (N, 3) rect points inside the (7,) box grown by ``margin_m`` on every side."""
    grown = grown_box(box7, margin_m)
    reach = np.hypot(grown[4], grown[5]) / 2
    near = np.abs(object_points[:, [0, 2]] - grown[[0, 2]]).max(axis=1) <= reach
    candidates = object_points[near]
    return candidates[points_in_boxes_rect(candidates, grown[None])[:, 0]]


def refine_box(
    box7: np.ndarray, object_points: np.ndarray, config: RefinementConfig
) -> tuple[np.ndarray, Refinement]:
    """The (7,) rect box ``[x, y, z, h, w, l, ry]`` re-fitted to the frame's (N, 3) rect points
    above the ground, and what was done. Height, size and bottom y are kept."""
    box7 = np.asarray(box7, np.float64)
    gathered = points_near_box(object_points, box7, config.box_margin_m)
    if len(gathered) < config.min_points:
        return box7, Refinement(
            False,
            f"too few points: {len(gathered)} < refinement min_points {config.min_points}",
            points_in=len(gathered),
        )
    kept = gathered[largest_cluster(gathered, config.cluster_eps_m, config.cluster_min_samples)]
    if len(kept) < config.min_points:
        return box7, Refinement(
            False,
            f"too few clustered points: {len(kept)} of {len(gathered)} < refinement min_points "
            f"{config.min_points}",
            points_in=len(gathered),
            points_kept=len(kept),
        )
    xz = kept[:, [0, 2]]
    _, width, length = box7[3:6]
    yaw, notes = _trusted_yaw(xz, box7[6], width, config)
    centre = contain_points_bev(xz, box7, yaw)
    shift = float(np.linalg.norm(centre - box7[[0, 2]]))
    if shift > config.max_center_shift_m:
        notes.append(
            f"centre kept: re-fit moves it {shift:.2f} m > max_center_shift_m "
            f"{config.max_center_shift_m}"
        )
        centre, shift = box7[[0, 2]], 0.0
    else:
        notes.append(f"centre moved {shift:.2f} m to hold the points")
    refined = box7.copy()
    refined[[0, 2]] = centre
    refined[6] = yaw
    yaw_change = float(wrap_angle(yaw - box7[6]))
    applied = shift > 0 or yaw_change != 0
    return refined, Refinement(
        applied, "; ".join(notes), len(gathered), len(kept), yaw_change, shift
    )


def _trusted_yaw(
    xz: np.ndarray, yaw: float, width: float, config: RefinementConfig
) -> tuple[float, list[str]]:
    """The PCA yaw where it can be trusted, else ``yaw``; and a note saying which."""
    pca_yaw, elongation = principal_yaw(xz, width, reference=yaw)
    if elongation < config.min_elongation:
        return float(yaw), [
            f"yaw kept: footprint elongation {elongation:.1f} < min_elongation "
            f"{config.min_elongation}"
        ]
    pca_yaw = resolve_heading(pca_yaw, yaw)
    change = abs(float(np.degrees(wrap_angle(pca_yaw - yaw))))
    if change > config.max_yaw_change_deg:
        return float(yaw), [
            f"yaw kept: PCA yaw differs by {change:.0f} deg > max_yaw_change_deg "
            f"{config.max_yaw_change_deg}"
        ]
    return pca_yaw, [f"yaw from PCA (elongation {elongation:.1f}, change {change:.1f} deg)"]
