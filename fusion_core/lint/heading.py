"""The heading against the points: ``heading`` when a well-observed object's principal axis in
the bird's-eye plane (:func:`~fusion_core.pointcloud.fit_axes_pca`) crosses its box's length
axis.

The object's points are the DBSCAN cluster (the lifting's settings) that holds most of the
box's own points, among the points above the ground within the box's circumscribed disc (a
rotated box still covers the middle of its object, and the disc the whole of it). The axes are
those of the cluster's footprint, the bird's-eye cells it occupies, so that the densely sampled
near face does not pull them. It is well observed when it has enough points, spans along
its principal axis most of the class's prior length (the sensor saw a long side, so the
principal axis is the length axis) and is clearly longer than wide (a near-square footprint has
no principal axis to speak of: a few points turn it). An L of both sides, evenly weighted,
tilts the principal axis by at most about 12° for a car's proportions.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fusion_core.fusion.clustering import found_clusters
from fusion_core.geometry import points_in_boxes_rect
from fusion_core.lint.findings import Flag, LintRule, Severity
from fusion_core.lint.ground import footprint_column
from fusion_core.lint.scene import FrameScene, LintBox
from fusion_core.lint.thresholds import LintThresholds
from fusion_core.pointcloud import fit_axes_pca


def object_cluster(scene: FrameScene, box7: np.ndarray, t: LintThresholds) -> np.ndarray | None:
    """(K, 3) rect points of the object a (7,) box stands on, or None when no cluster holds
    any of the box's points."""
    x, y, z, h, w, length, _ = np.asarray(box7, np.float64)
    radius = np.hypot(length, w) / 2 + t.ring_inner_m
    rows = scene.near(x, z, radius)
    points, heights = scene.points_rect[rows], scene.heights_m[rows]
    near = np.hypot(points[:, 0] - x, points[:, 2] - z) <= radius
    near &= (heights > t.clearance_m) & (points[:, 1] >= y - h - t.ring_inner_m)
    near &= points[:, 1] <= y + t.ring_inner_m
    around = points[near]
    lifting = scene.lifting
    labels, names, _ = found_clusters(around, lifting.cluster_eps_m, lifting.cluster_min_samples)
    if not len(names):
        return None
    in_box = points_in_boxes_rect(around, footprint_column(box7, 0.0)[None])[:, 0]
    held = np.array([(in_box & (labels == name)).sum() for name in names])
    if held.max() == 0:
        return None
    return around[labels == names[int(np.argmax(held))]]


def footprint_cells(points_rect: np.ndarray, cell_m: float) -> np.ndarray:
    """(C, 2) centres of the bird's-eye cells of side ``cell_m`` that (N, 3) rect points
    occupy: the footprint with every part weighted alike, however densely the sensor sampled
    it (the faces turned to it, near ones most)."""
    cells = np.unique(np.floor(points_rect[:, [0, 2]] / cell_m).astype(np.int64), axis=0)
    return (cells + 0.5) * cell_m


@dataclass(frozen=True, slots=True)
class ObservedAxis:
    """The principal axis of a well-observed object: ``axis`` (2,) unit rect (x, z), the
    cluster's ``points``, its footprint's extents along the axis and across it, metres."""

    axis: np.ndarray
    points: int
    extent_m: float
    across_m: float


def observed_axis(
    scene: FrameScene, box7: np.ndarray, class_name: str, t: LintThresholds
) -> ObservedAxis | None:
    """The principal axis of the object a (7,) rect box of ``class_name`` stands on, where it
    is well observed and the class is elongated enough to have one; else None."""
    prior = scene.priors.get(class_name)
    if prior is None:
        return None
    _, prior_w, prior_l = prior.hwl_m
    if prior_l < t.heading_min_aspect * prior_w:
        return None
    cluster = object_cluster(scene, box7, t)
    if cluster is None or len(cluster) < t.heading_min_points:
        return None
    axes, extents = fit_axes_pca(footprint_cells(cluster, t.heading_cell_m))
    extent_m, across_m = (float(high - low) for low, high in extents)
    if extent_m < t.heading_min_extent * prior_l or extent_m < t.heading_min_elongation * across_m:
        return None
    return ObservedAxis(axes[0], len(cluster), extent_m, across_m)


def heading_flag(scene: FrameScene, box: LintBox, t: LintThresholds) -> Flag | None:
    """``heading`` when the angle between the box's length axis and its well-observed
    object's principal axis exceeds ``t.heading_warning_deg``."""
    observed = observed_axis(scene, box.box7, box.class_name, t)
    if observed is None:
        return None
    rotation_y = float(box.box7[6])
    length_axis = np.array([np.cos(rotation_y), -np.sin(rotation_y)])
    angle_deg = float(np.degrees(np.arccos(np.clip(abs(observed.axis @ length_axis), 0.0, 1.0))))
    if angle_deg <= t.heading_warning_deg:
        return None
    severity = Severity.ERROR if angle_deg > t.heading_error_deg else Severity.WARNING
    message = (
        f"length axis {angle_deg:.0f}° off the principal axis of its {observed.points} points "
        f"({observed.extent_m:.1f} m long)"
    )
    values = (
        ("angle_deg", round(angle_deg, 1)),
        ("cluster_points", observed.points),
        ("axis_extent_m", round(observed.extent_m, 2)),
        ("across_extent_m", round(observed.across_m, 2)),
    )
    return Flag(LintRule.HEADING, severity, message, values)
