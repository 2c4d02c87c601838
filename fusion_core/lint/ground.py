"""The ground under a box: ``off-ground`` when its bottom floats above the road or is sunk into it.

The frame's ground is the plane the fusion fits (:func:`~fusion_core.fusion.points_in_view.
fit_ground`, RANSAC over the points the camera sees, or the level prior). A plane drifts from
a real road with distance (grade changes, camber: half a metre at 60 m on the shared frames), so
the ground *under the box* is the plane corrected by the returns in a ring around the
footprint: the ground is the lowest surface there, so its height is a low quantile of theirs
(objects and kerbs stand above it; the few returns below it are noise). Where the ring has too
few returns the plane alone cannot place the box, and a finding is only ``info``.
"""

from __future__ import annotations

import numpy as np

from fusion_core.geometry import points_in_boxes_rect
from fusion_core.lint.findings import Flag, LintRule, Severity
from fusion_core.lint.scene import FrameScene, LintBox
from fusion_core.lint.thresholds import LintThresholds

#: a box stretched this far up and down holds every point above or below its footprint
_TALL_M = 1e4


def footprint_column(box7: np.ndarray, grow_m: float) -> np.ndarray:
    """(7,) a rect box whose footprint is ``box7``'s grown by ``grow_m`` on every side and
    which reaches every height: :func:`points_in_boxes_rect` with it tests the footprint."""
    column = np.array(box7, np.float64)
    column[1], column[3] = _TALL_M / 2, _TALL_M
    column[4] += 2 * grow_m
    column[5] += 2 * grow_m
    return column


def local_ground_m(scene: FrameScene, box7: np.ndarray, t: LintThresholds) -> tuple[float, int]:
    """The ground's height above the fitted plane around a (7,) rect box, metres (0 where the
    ring holds fewer than ``t.ring_min_points`` returns within ``t.ground_band_m`` of the
    plane), and how many returns there are."""
    heights = scene.heights_m
    reach_m = np.hypot(box7[4], box7[5]) / 2 + t.ring_outer_m
    candidates = scene.near(box7[0], box7[2], reach_m)
    candidates = candidates[np.abs(heights[candidates]) < t.ground_band_m]
    points = scene.points_rect[candidates]
    outer = footprint_column(box7, t.ring_outer_m)
    inner = footprint_column(box7, t.ring_inner_m)
    inside = points_in_boxes_rect(points, np.stack([outer, inner]))
    ring = candidates[inside[:, 0] & ~inside[:, 1]]
    if len(ring) < t.ring_min_points:
        return 0.0, len(ring)
    return float(np.quantile(heights[ring], t.ground_quantile)), len(ring)


def ground_flag(scene: FrameScene, box: LintBox, t: LintThresholds) -> Flag | None:
    """``off-ground`` when the box's bottom lies more than ``t.ground_warning_m`` from the
    ground beneath it."""
    plane = scene.in_view.ground
    bottom_m = float(plane.height(np.asarray(box.box7[:3], np.float64)[None])[0])
    local_m, ring_points = local_ground_m(scene, box.box7, t)
    offset_m = bottom_m - local_m
    if abs(offset_m) <= t.ground_warning_m:
        return None
    local = ring_points >= t.ring_min_points
    severity = Severity.ERROR if abs(offset_m) > t.ground_error_m else Severity.WARNING
    if not local:
        severity = Severity.INFO
    where = "above" if offset_m > 0 else "below"
    basis = (
        f"{ring_points} returns around it"
        if local
        else "the fitted plane alone: too few returns around it"
    )
    message = f"bottom {abs(offset_m):.2f} m {where} the ground ({basis})"
    values = (
        ("bottom_above_ground_m", round(offset_m, 3)),
        ("bottom_above_plane_m", round(bottom_m, 3)),
        ("local_ground_above_plane_m", round(local_m, 3)),
        ("ring_ground_points", ring_points),
        ("plane_fitted", int(scene.in_view.ground_fitted)),
    )
    return Flag(LintRule.OFF_GROUND, severity, message, values)
