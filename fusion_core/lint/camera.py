"""Camera against 3D: ``class-disagrees`` when the two streams that name an object name
different classes, ``mask-overlap`` when the 3D box's projection hardly covers the camera
mask's box, ``mask-depth`` when the mask's LiDAR points span more depth than its class can.

A mask shows the visible part of its object, so its box lies inside the projection of a right
3D box however occluded the object is: the share of the mask's box inside the projection
(not their IoU, which occlusion lowers) is what a right box keeps near 1. The points a mask
lifts are those the fusion lifts (above the ground, inside the eroded mask); their depth span
along the viewing ray can reach the class's footprint diagonal, no more, unless the mask
bleeds onto what lies behind (or in front of) its object.
"""

from __future__ import annotations

import math

import numpy as np

from fusion_core.evaluation.rules import neighbour_of
from fusion_core.fusion.lifting import points_in_detection
from fusion_core.geometry import mask_bounds, project_boxes_to_image
from fusion_core.lint.findings import Flag, LintRule, Severity
from fusion_core.lint.scene import FrameScene, LintBox
from fusion_core.lint.thresholds import LintThresholds

#: fewer mask points than this give no depth span worth judging
MIN_MASK_POINTS = 10


def class_flag(scene: FrameScene, box: LintBox, t: LintThresholds) -> Flag | None:
    """``class-disagrees`` when the two namings differ (a label of the camera class's ignored
    neighbour, Van for Car, agrees); an error when both are at least ``t.confident_score``."""
    if len(box.namings) != 2:
        return None
    first, second = box.namings
    if first.class_name == second.class_name:
        return None
    names = np.array([second.class_name])
    if neighbour_of(names, first.class_name)[0]:
        return None
    confident = min(first.score, second.score) >= t.confident_score
    message = (
        f"{first.stream} says {first.class_name} ({first.score:.2f}), "
        f"{second.stream} says {second.class_name} ({second.score:.2f})"
    )
    values = (
        (f"{first.stream}_class", first.class_name),
        (f"{first.stream}_score", round(first.score, 3)),
        (f"{second.stream}_class", second.class_name),
        (f"{second.stream}_score", round(second.score, 3)),
    )
    severity = Severity.ERROR if confident else Severity.WARNING
    return Flag(LintRule.CLASS_DISAGREES, severity, message, values)


def mask_box(scene: FrameScene, index: int) -> np.ndarray:
    """(4,) image box (x1, y1, x2, y2) of detection ``index``'s mask pixels (its box where it
    has no mask, or an empty one), pixels."""
    camera = scene.camera
    bounds = None if camera.mask is None else mask_bounds(camera.mask[index])
    return np.asarray(camera.xyxy[index], np.float64) if bounds is None else bounds


def overlap_flag(scene: FrameScene, box: LintBox, t: LintThresholds) -> Flag | None:
    """``mask-overlap`` when less than ``t.mask_inside_warning`` of the mask's box lies inside
    the 3D box's projection."""
    if box.camera_index is None or scene.camera is None:
        return None
    frame = scene.frame
    projected = project_boxes_to_image(box.box7[None], frame.calib.P2, frame.image_shape)[0]
    mask = mask_box(scene, box.camera_index)
    area = (mask[2] - mask[0]) * (mask[3] - mask[1])
    if area <= 0:
        return None
    if np.isnan(projected).any():
        inside = 0.0
    else:
        width = min(mask[2], projected[2]) - max(mask[0], projected[0])
        height = min(mask[3], projected[3]) - max(mask[1], projected[1])
        inside = max(width, 0.0) * max(height, 0.0) / area
    if inside >= t.mask_inside_warning:
        return None
    severity = Severity.ERROR if inside < t.mask_inside_error else Severity.WARNING
    message = f"only {inside:.0%} of the camera mask's box lies inside the 3D box's projection"
    values = (
        ("mask_inside_fraction", round(inside, 3)),
        ("mask_box_px", [round(float(v), 1) for v in mask]),
        ("projected_box_px", [None if math.isnan(v) else round(float(v), 1) for v in projected]),
    )
    return Flag(LintRule.MASK_OVERLAP, severity, message, values)


def depth_flag(scene: FrameScene, box: LintBox, t: LintThresholds) -> Flag | None:
    """``mask-depth`` when the mask's points span more range than the camera class's footprint
    diagonal at its prior size plus ``t.mask_depth_sigma`` spreads (an error past twice it)."""
    camera = scene.camera
    if box.camera_index is None or camera is None or camera.mask is None:
        return None
    camera_class = str(camera.class_name[box.camera_index])
    prior = scene.priors.get(camera_class)
    if prior is None:
        return None
    in_view = scene.in_view
    inside = points_in_detection(in_view, camera, box.camera_index, scene.lifting.mask_erosion_px)
    if len(inside) < MIN_MASK_POINTS:
        return None
    points = in_view.points_rect[inside]
    ranges = np.hypot(points[:, 0], points[:, 2])
    q = t.mask_depth_quantile
    near_m, far_m = np.quantile(ranges, [q, 1 - q])
    span_m = float(far_m - near_m)
    _, w, length = np.asarray(prior.hwl_m) + t.mask_depth_sigma * np.asarray(prior.spread_hwl_m)
    limit_m = float(np.hypot(w, length))
    if span_m <= limit_m:
        return None
    severity = Severity.ERROR if span_m > 2 * limit_m else Severity.WARNING
    message = (
        f"the {camera_class} mask's {len(points)} points span {span_m:.1f} m in depth, more than "
        f"the class's {limit_m:.1f} m footprint diagonal: it bleeds onto what lies behind"
    )
    values = (
        ("mask_points", len(points)),
        ("depth_span_m", round(span_m, 2)),
        ("near_m", round(float(near_m), 2)),
        ("far_m", round(float(far_m), 2)),
        ("limit_m", round(limit_m, 2)),
    )
    return Flag(LintRule.MASK_DEPTH, severity, message, values)
