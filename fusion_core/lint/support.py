"""LiDAR support: a box with no points at all (``no-points``), or far fewer than the beams that
reach it predict (``few-points``).

The expected count is the number of the HDL-64E's shots (:data:`~fusion_core.lint.beams.HDL64E`)
that meet the box above its bottom slab, ``clearance_m`` (the wheels and the ground returns a
bottom face gathers). The scan's returns along those rays read before the box (an occluder: the
ray never reached it), inside it, or beyond it (the sensor saw through the box's space). Of the
rays not occluded, a right box returns from most: the sensor returns from a 10 %-reflective
target with margin out to ``return_range_m``; glass, black paint at a grazing angle and mirrors
lose some. A person or a cyclist fills only part of the box (:data:`SILHOUETTE_FILL`): the
share expected of theirs is scaled by it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fusion_core.geometry import points_in_boxes_rect
from fusion_core.lint.beams import (
    HDL64E,
    BeamModel,
    angular_window,
    ray_box_intervals,
    ray_directions,
)
from fusion_core.lint.findings import Flag, LintRule, Severity
from fusion_core.lint.scene import FrameScene, LintBox
from fusion_core.lint.thresholds import LintThresholds

#: the share of its box's side a person or a rider on a bicycle fills (about 0.5 m² of a
#: pedestrian's 1.15 m² box face, 1 m² of a cyclist's 3 m²); a vehicle's body fills its box
SILHOUETTE_FILL = {"Pedestrian": 0.45, "Person_sitting": 0.45, "Cyclist": 0.3}


#: the scan's points are taken from the box's angular window widened by this, degrees (its
#: elevations are sampled along the edges, so a grazing ray may lie just outside it)
_MARGIN_DEG = 0.5


@dataclass(frozen=True, slots=True)
class Support:
    """What the sensor saw of one box: ``expected_rays`` of the model meet it (above its bottom
    slab); of the scan's returns on rays through it, ``occluded`` lie before it, ``inside`` in it
    and ``beyond`` behind it; ``points_in_box`` counts every point in the box above its bottom
    slab (ground returns in a box's bottom face are no sign of an object);
    ``range_m`` is the box centre's range from the sensor."""

    expected_rays: int
    occluded: int
    inside: int
    beyond: int
    points_in_box: int
    range_m: float

    @property
    def visible_rays(self) -> int:
        """The model's rays that reach the box unobstructed (never negative)."""
        return max(self.expected_rays - self.occluded, 0)

    @property
    def return_ratio(self) -> float:
        """The share of the unobstructed rays that returned from inside the box."""
        return self.inside / self.visible_rays if self.visible_rays else 0.0


def box_support(
    scene: FrameScene,
    box7: np.ndarray,
    clearance_m: float,
    tolerance_m: float,
    model: BeamModel = HDL64E,
) -> Support | None:
    """The :class:`Support` of a (7,) rect box; None when the sensor stands in its footprint
    or the box is no taller than its bottom slab."""
    box7 = np.asarray(box7, np.float64)
    upper = box7.copy()
    upper[1] -= clearance_m  # the bottom slab left out
    upper[3] -= clearance_m
    window = angular_window(upper, scene.frame.calib)
    if window is None or upper[3] <= 0:
        return None
    (low_el, high_el), (low_az, high_az) = window
    candidates = scene.in_azimuths((low_az + high_az) / 2, (high_az - low_az) / 2 + _MARGIN_DEG)
    elevation = scene.angles_deg[0][candidates]
    near = (elevation >= low_el - _MARGIN_DEG) & (elevation <= high_el + _MARGIN_DEG)
    candidates = candidates[near]
    points = scene.points_rect[candidates]
    in_box = int(points_in_boxes_rect(points, upper[None]).sum())

    to_rect = scene.frame.calib.velo_to_rect[:3, :3]
    shots = model.rays_in(*window)
    entry, exit_ = ray_box_intervals(
        scene.sensor_rect, ray_directions(shots[:, 0], shots[:, 1]) @ to_rect.T, upper
    )
    expected = int((entry <= exit_).sum())

    ranges = scene.ranges_m[candidates]
    directions = (points - scene.sensor_rect) / np.maximum(ranges, 1e-9)[:, None]
    entry, exit_ = ray_box_intervals(scene.sensor_rect, directions, upper)
    through = entry <= exit_
    entry, exit_, ranges = entry[through], exit_[through], ranges[through]
    before = ranges < entry - tolerance_m
    beyond = ranges > exit_ + tolerance_m
    centre = box7[:3] - np.array([0.0, box7[3] / 2, 0.0])
    return Support(
        expected_rays=expected,
        occluded=int(before.sum()),
        inside=int((~before & ~beyond).sum()),
        beyond=int(beyond.sum()),
        points_in_box=in_box,
        range_m=float(np.linalg.norm(centre - scene.sensor_rect)),
    )


def support_flag(scene: FrameScene, box: LintBox, t: LintThresholds) -> Flag | None:
    """``no-points`` for an empty box, ``few-points`` for one the sensor should have filled."""
    support = box_support(scene, box.box7, t.clearance_m, t.range_tolerance_m)
    if support is None:
        return None
    values = (
        ("range_m", round(support.range_m, 2)),
        ("expected_rays", support.expected_rays),
        ("occluded_rays", support.occluded),
        ("visible_rays", support.visible_rays),
        ("points_inside", support.inside),
        ("points_beyond", support.beyond),
        ("points_in_box", support.points_in_box),
        ("return_ratio", round(support.return_ratio, 3)),
    )
    seen = support.visible_rays >= t.min_visible_rays and support.range_m <= t.return_range_m
    if support.points_in_box == 0:
        if seen:
            message = (
                f"no LiDAR point in the box above its bottom slab, though "
                f"{support.visible_rays} of the sensor's rays reach it unobstructed at "
                f"{support.range_m:.0f} m"
            )
            return Flag(LintRule.NO_POINTS, Severity.ERROR, message, values)
        message = (
            f"no LiDAR point in the box above its bottom slab ({support.visible_rays} "
            f"unobstructed rays at {support.range_m:.0f} m: the sensor can hardly see it)"
        )
        return Flag(LintRule.NO_POINTS, Severity.INFO, message, values)
    fill = SILHOUETTE_FILL.get(box.class_name, 1.0)
    if not seen or support.return_ratio >= t.few_points_warning * fill:
        return None
    error = support.return_ratio < t.few_points_error * fill
    severity = Severity.ERROR if error else Severity.WARNING
    message = (
        f"{support.inside} points above the bottom slab where {support.visible_rays} "
        f"unobstructed rays meet the box ({support.return_ratio:.0%}); "
        f"{support.beyond} returns lie beyond it"
    )
    return Flag(LintRule.FEW_POINTS, severity, message, values)
