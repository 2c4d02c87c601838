"""Every threshold of lint, with its unit; docs/lint.md argues each from the sensor or the priors.

The values are not fitted to any frames: each follows from the HDL-64E's specification, the
geometry of a box seen by it, or the spread of KITTI's own 7481 label files (the class priors).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, slots=True, kw_only=True)
class LintThresholds:
    """Thresholds of the rules (metres, degrees, fractions, counts).

    Support (``few-points``, ``no-points``): a box is judged only within ``return_range_m``
    (half the 50 m at which the sensor still sees a dark, 10 %-reflective target: a return 4
    times the weakest it detects) and when
    at least ``min_visible_rays`` of the beam model's rays reach it unobstructed;
    ``few_points_warning`` / ``few_points_error``: the share of those rays that return from
    inside the box below which a box is suspicious / implausible. ``range_tolerance_m``: a
    return within this of the box's faces counts as inside (the sensor's 2 cm range accuracy,
    with room for the faces of a label). ``clearance_m``: the bottom slab of a box that support
    ignores (ground returns, wheels).

    Ground (``off-ground``): ``ground_warning_m`` / ``ground_error_m``, how far the box's bottom
    may lie above or below the ground beneath it; the local ground is the ``ground_quantile``
    of the heights of the returns within ``ground_band_m`` of the fitted plane between
    ``ring_inner_m`` and ``ring_outer_m`` around the footprint, where at least
    ``ring_min_points`` exist.

    Sizes (``size-prior``): ``size_warning_sigma`` / ``size_error_sigma``, how many robust
    spreads of the class prior a height, width or length may lie from the median.

    Camera (``mask-overlap``, ``mask-depth``, ``class-disagrees``): ``mask_inside_warning`` /
    ``mask_inside_error``, the share of the mask's box inside the 3D box's projection;
    ``mask_depth_sigma``: the class's footprint diagonal is taken at its prior size plus this
    many spreads, and a mask whose points' depth span (between ``mask_depth_quantile`` and its
    complement) exceeds it once is a warning, twice an error; ``label_camera_iou``: the 2D IoU
    at which a label is paired with a camera detection; ``confident_score``: both streams at
    least this sure make a class disagreement an error.

    Heading (``heading``): judged on a well-observed object, a cluster of at least
    ``heading_min_points`` whose extent along its principal axis is at least
    ``heading_min_extent`` of the class's prior length and at least ``heading_min_elongation``
    times its extent across (the eigenvalues then differ by 2.25 times), for classes at least
    ``heading_min_aspect`` times longer than wide; ``heading_warning_deg`` /
    ``heading_error_deg``: the angle between the box's length axis and the principal axis of the
    cluster's footprint, its bird's-eye cells of side ``heading_cell_m`` (about the spacing of
    neighbouring shots at 30 m).
    """

    return_range_m: float = 25.0
    min_visible_rays: int = 20
    few_points_warning: float = 0.2
    few_points_error: float = 0.05
    range_tolerance_m: float = 0.1
    clearance_m: float = 0.25
    ground_warning_m: float = 0.4
    ground_error_m: float = 0.8
    ground_band_m: float = 1.0
    ground_quantile: float = 0.1
    ring_inner_m: float = 0.3
    ring_outer_m: float = 2.0
    ring_min_points: int = 10
    size_warning_sigma: float = 6.0
    size_error_sigma: float = 10.0
    mask_inside_warning: float = 0.5
    mask_inside_error: float = 0.2
    mask_depth_sigma: float = 3.0
    mask_depth_quantile: float = 0.25
    label_camera_iou: float = 0.5
    confident_score: float = 0.5
    heading_min_points: int = 30
    heading_min_extent: float = 0.6
    heading_min_aspect: float = 2.0
    heading_warning_deg: float = 30.0
    heading_error_deg: float = 60.0
    heading_cell_m: float = 0.1
    heading_min_elongation: float = 1.5


#: the thresholds docs/lint.md argues
DEFAULT_THRESHOLDS = LintThresholds()
