"""A box fitted to what the sensor sees of an object: position, size and yaw.

Rect frame (x right, y down, z forward, metres), the LiDAR near the origin. Where refinement
(:mod:`.refine`) keeps a box's size, :func:`fit_box` estimates it:

* the evidence (:func:`gather_points`): the points above the ground in and around the box (the
  box grown to the class's large sizes, so that a box too short still gathers its object), the
  DBSCAN cluster the box itself holds most of (not a neighbour the grown box reaches);
* the yaw (:func:`footprint`): the edges of the rectangle the points lie nearest in the
  least-squares sense (each side the sensor sees counts by its points), the one of its two axes
  nearer the box's heading taken as the length; a class whose footprint is nearly square (a
  pedestrian) keeps its heading, which its few points cannot give;
* what each side shows: a face turned to the sensor, spanning a few azimuth steps, shows its
  whole extent, so the axis along it is *measured* — the points' extent is the size plus an
  excess, normal of a spread, both measured on a labelled drive the fit is not judged on
  (:data:`EXTENT_MODELS`; a car's points reach its label's ends, a share of faces is cut by an
  occluder) — unless implausibly short for the class; an axis the sensor looks along, or one
  far too short for a whole face (occluded), shows a lower bound. The top is the points' height
  above the ground, short of the roof by half a beam step at that range;
* what the camera sees: the box's projection should cover the object's camera mask and no more
  (:class:`Silhouette`, each edge's excess and spread measured on the same drive,
  :data:`MASK_EDGES`): its top is the roof's far edge, which the LiDAR may miss (glass, a roof
  met at grazing incidence), its sides place the far end of a car turned to the camera (one
  aligned with its axis shows its near corners there);
* the size: the class's joint (h, w, l) distribution (:mod:`.sizes`, the KITTI training labels
  less the sample pack's frames), each size weighted by the likelihood of all that evidence,
  and the size of best *expected* 3D IoU with the object taken
  (:meth:`~.sizes.ClassSizes.best_size`): the unseen length of a tall car is a tall car's;
* the position: the points' extents completed to that size away from the sensor
  (:func:`~fusion_core.pointcloud.complete_extents`), the bottom on the road seen around the
  object (the frame's ground plane where too little of it is seen).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.special import erfc

from fusion_core.config import RefinementConfig
from fusion_core.fusion.clustering import found_clusters
from fusion_core.fusion.priors import ClassPrior
from fusion_core.fusion.refine import grown_box, points_near_box, resolve_heading
from fusion_core.fusion.sizes import ClassSizes, class_sizes
from fusion_core.geometry import (
    box_corners_rect,
    iou_2d,
    mask_bounds,
    points_in_boxes_rect,
    project_boxes_extent,
    wrap_angle,
)
from fusion_core.model import Detections2D, Refinement
from fusion_core.pointcloud import (
    GroundPlane,
    complete_extents,
    extents_along,
    fit_rectangle_least_squares,
)

#: the box is grown to the class's size this many spreads above its median (and by refinement's
#: ``box_margin_m`` on every side) to gather points: a box too short still gathers its object;
#: a wider reach merges neighbours parked less than DBSCAN's eps apart into one cluster
GATHER_SPREADS = 2.0
#: the HDL-64E's vertical angle between beams (about 0.4°, radians): the highest beam on a roof
#: lies up to one such step below its edge, half a step on average, uniformly spread
BEAM_STEP_RAD = float(np.radians(0.4))
#: the scanner's range noise (metres), what a height measured at short range is uncertain by
RANGE_SIGMA_M = 0.03
#: a measured height this many spreads above the class's median is not the object's: DBSCAN
#: merged something above it (a branch, a sign); it is no evidence of the height
MAX_EXCESS_SPREADS = 4.0
#: a face is seen whole (its extent measured) where it spans at least this angle from the sensor
#: (radians): 3 azimuth steps of the HDL-64E at 10 Hz (0.17° each), so that its ends are hit;
#: at grazing incidence or long range fewer columns cross it and its ends are not found
MIN_FACE_ANGLE_RAD = float(np.radians(3 * 0.17))
#: a face's extent this many spreads below the class's median is not the whole face but the part
#: that an occluder, the range or the ground left in view: a lower bound, not a measurement
MAX_SHORTFALL_SPREADS = 2.5
#: the top of the object is the points' height at this quantile (a stray point above it, a
#: branch or a sign merged by DBSCAN, does not lift it)
TOP_QUANTILE = 0.02
#: a class whose median length is below this many times its width is nearly square in the
#: bird's-eye view: its few points give no heading
MIN_ASPECT_FOR_YAW = 1.5
#: the road under an object is sought within this of the frame's ground plane (metres: a
#: slope of 2 % lifts it 0.5 m at 25 m), in a ring this wide around the object's footprint
#: (metres: the road beside it, past its own lowest points), from at least this many points
ROAD_BAND_M = 0.5
ROAD_RING_M = 1.5
MIN_ROAD_POINTS = 10
SQRT2 = math.sqrt(2.0)


@dataclass(frozen=True, slots=True)
class ExtentModel:
    """How the points' extent along a face seen whole relates to the label's size, along the
    (length, width) axes: ``excess_m`` (2,) the median of extent − size, ``sigma_m`` (2,) its
    robust spread, metres; ``cut_share`` (2,) the share of such faces cut short by an occluder
    (extent − size more than :data:`CUT_SPREADS` spreads below the median), of which any part
    may be seen."""

    excess_m: tuple[float, float]
    sigma_m: tuple[float, float]
    cut_share: tuple[float, float] = (0.0, 0.0)


#: an extent this many spreads short of the size is not the face seen whole but cut
CUT_SPREADS = 3.0
#: a class no labelled drive measures: the points end short of the outline (rounded corners,
#: limbs, met by grazing rays) by about 0.15 m, uncertain by as much (the first fit's values)
UNMEASURED_EDGES = ExtentModel((-0.15, -0.15), (0.15, 0.15))
#: measured on the labelled drive the fit is not judged on (tracking 0001, frames 31–50:
#: ``python scripts/measure_fit_extents.py``: 66 lengths and 86 widths of cars)
EXTENT_MODELS = {"Car": ExtentModel((0.02, 0.05), (0.18, 0.21), (0.08, 0.0))}
#: the yaw is searched every this many degrees (a car's 4 m side turned by half a step moves
#: its ends by 2 cm, below the points' spacing)
YAW_STEP_DEG = 0.5


@dataclass(frozen=True, slots=True)
class MaskEdge:
    """Where an instance mask's outermost row or column lies against its object's projected 3D
    box: ``excess_px`` the median of how far the mask reaches past the box's edge (negative: it
    stops inside), normal of a spread with a pixel part ``sigma_px`` (the mask's resolution)
    and a metric part ``sigma_m`` (the body's rounded outline, wider in pixels nearer the
    camera); an ``outlier_share`` of edges lies anywhere over the box's projection (an occluder
    cuts the mask short, or it bleeds onto a neighbour)."""

    excess_px: float
    sigma_px: float
    sigma_m: float = 0.0
    outlier_share: float = 0.0

    def density(
        self, reach_px: np.ndarray, depth_m: np.ndarray, focal_px: float, span_px: np.ndarray
    ) -> np.ndarray:
        """(N,) density of how far the mask reaches past the edge, ``reach_px`` (N,), for boxes
        at rect depths ``depth_m`` (N,) whose projections span ``span_px`` (N,) across the edge,
        seen with a focal length of ``focal_px``."""
        sigma = np.hypot(self.sigma_px, focal_px * self.sigma_m / np.maximum(depth_m, MIN_DEPTH_M))
        z = (reach_px - self.excess_px) / sigma
        normal = np.exp(-0.5 * z * z) / (sigma * math.sqrt(2 * math.pi))
        return (1 - self.outlier_share) * normal + self.outlier_share / np.maximum(span_px, 1.0)


#: per class, the mask's (top, sides) against the box's projection, of greatest likelihood on the
#: labelled drive the fit is not judged on, with the YOLOv8n-seg model of the dev and val runs
#: (tracking 0001, frames 31–50: ``python scripts/measure_mask_edges.py``: 100 tops, 194 sides
#: of cars); a class not measured uses its top alone, at the silhouette's own uncertainty
MASK_EDGES = {"Car": (MaskEdge(0.1, 2.9, 0.027, 0.0), MaskEdge(-1.5, 3.5, 0.084, 0.189))}
#: a box with a corner nearer the camera's plane than this (metres) has an unbounded projection
MIN_DEPTH_M = 0.1
#: a box's own mask is one whose 2D box overlaps the box's projection by at least this IoU
MIN_MASK_IOU = 0.5


@dataclass(frozen=True, slots=True)
class Silhouette:
    """What an object's camera mask shows of its outline, image_2 pixels: ``top_row`` the row of
    its highest pixel (None where the image's top cuts it), ``columns`` its leftmost column and
    the one past its rightmost (None for a side the image's border cuts); ``p2`` (3, 4) the
    rect → image projection, ``sigma_px`` the uncertainty of an edge no drive measured. A box's
    projection should cover the mask and no more (:data:`MASK_EDGES`): the top is the roof's
    far edge for a car below the camera, which the LiDAR's beams may miss (glass, a roof met at
    grazing incidence); the sides place the far end of a car turned to the camera."""

    top_row: float | None
    columns: tuple[float | None, float | None]
    p2: np.ndarray
    sigma_px: float

    @classmethod
    def of_mask(cls, mask: np.ndarray, p2: np.ndarray, sigma_px: float) -> Silhouette | None:
        """The silhouette of an (H, W) bool mask, each edge within ``sigma_px`` of the image's
        border left out (cut by it); None for an empty mask."""
        bounds = mask_bounds(mask)
        if bounds is None:
            return None
        left, top, right, _ = (float(v) for v in bounds)
        return cls(
            top if top > sigma_px else None,
            (
                left if left > sigma_px else None,
                right if right < mask.shape[1] - sigma_px else None,
            ),
            np.asarray(p2, np.float64),
            sigma_px,
        )

    @classmethod
    def covering(
        cls,
        box7: np.ndarray,
        class_name: str,
        detections: Detections2D,
        p2: np.ndarray,
        sigma_px: float,
    ) -> Silhouette | None:
        """The silhouette of the mask of ``class_name`` among ``detections`` that the (7,) rect
        box's projection pairs with (2D IoU ≥ :data:`MIN_MASK_IOU` between the mask's box and
        the projection's, the best), or None: a box's own mask, chosen from the box alone, not
        from how fusion matched it."""
        if detections.mask is None or not len(detections.class_name):
            return None
        rows = np.flatnonzero(np.asarray(detections.class_name) == class_name)
        projected = project_boxes_extent(np.asarray(box7, np.float64)[None], p2)
        if not len(rows) or np.isnan(projected).any():
            return None
        overlap = iou_2d(projected, np.asarray(detections.xyxy, np.float64)[rows])[0]
        best = int(np.argmax(overlap))
        if overlap[best] < MIN_MASK_IOU:
            return None
        return cls.of_mask(detections.mask[rows[best]], p2, sigma_px)

    def likelihood(self, boxes: np.ndarray, class_name: str | None) -> np.ndarray:
        """(N,) likelihood of the mask's edges given each of the (N, 7) rect boxes of
        ``class_name``: each edge seen, how far the mask reaches past the box's projected edge
        is the class's :data:`MASK_EDGES` excess, normal of its spread, or, for its outlier
        share, anywhere over the box's projected extent. A box not wholly in front of the camera
        has likelihood 1 (no evidence)."""
        likelihood = np.ones(len(boxes))
        ahead = np.all(box_corners_rect(boxes)[..., 2] > MIN_DEPTH_M, axis=1)
        if not ahead.any():
            return likelihood
        box_left, box_top, box_right, box_bottom = project_boxes_extent(boxes[ahead], self.p2).T
        top, side = MASK_EDGES.get(class_name, (MaskEdge(0.0, self.sigma_px), None))
        width, height = box_right - box_left, box_bottom - box_top
        depth, focal = boxes[ahead, 2], float(self.p2[0, 0])
        left, right = self.columns
        reaches = (  # how far the mask reaches past each edge of the box's projection
            (None if self.top_row is None else box_top - self.top_row, top, height),
            (None if left is None else box_left - left, side, width),
            (None if right is None else right - box_right, side, width),
        )
        density = np.ones(len(box_left))
        for reach, model, span in reaches:
            if reach is not None and model is not None:
                density *= model.density(reach, depth, focal, span)
        likelihood[ahead] = density
        return likelihood


@dataclass(frozen=True, slots=True)
class Footprint:
    """What an object's points show of its footprint (rect BEV x, z, metres): ``yaw`` the
    heading of its length axis, ``axes`` (2, 2) its (length, width) unit axes as rows,
    ``extent`` (2, 2) the points' (min, max) along each, ``measured`` (2,) bool whether the face
    that shows each is seen whole (else the extent is a lower bound of the size)."""

    yaw: float
    axes: np.ndarray
    extent: np.ndarray
    measured: tuple[bool, bool]


def gather_points(
    box7: np.ndarray, object_points: np.ndarray, prior: ClassPrior, config: RefinementConfig
) -> tuple[np.ndarray, np.ndarray]:
    """The (K, 3) points of the (N, 3) rect points above the ground gathered around the (7,)
    box (grown to the class's large sizes and by ``config.box_margin_m``), and the (M, 3) of
    them in the DBSCAN cluster the box holds most of (all K where fewer than
    ``config.min_points`` are gathered)."""
    box7 = np.asarray(box7, np.float64)
    gathered = points_near_box(object_points, _gathering_box(box7, prior), config.box_margin_m)
    if len(gathered) < config.min_points:
        return gathered, gathered
    return gathered, gathered[_object_cluster(gathered, box7, config)]


def footprint(
    points: np.ndarray, yaw: float, prior: ClassPrior, model: ExtentModel = UNMEASURED_EDGES
) -> Footprint:
    """The :class:`Footprint` of an object's (M, 3) rect points, its heading near ``yaw``: a
    face that spans enough of the sensor's view shows its whole extent, unless the extent,
    less the ``model``'s excess, is implausibly short for the class (far below its median)."""
    xz = points[:, [0, 2]]
    fitted = _fitted_yaw(xz, yaw, prior)
    axes = np.array([[np.cos(fitted), -np.sin(fitted)], [np.sin(fitted), np.cos(fitted)]])
    extent = extents_along(xz, axes)
    seen = _measured_axes(extent, (prior.hwl_m[2], prior.hwl_m[1]))
    size = np.array([prior.hwl_m[2], prior.hwl_m[1]])
    spread = np.maximum([prior.spread_hwl_m[2], prior.spread_hwl_m[1]], 1e-3)
    plausible = (
        extent[:, 1] - extent[:, 0] - model.excess_m >= size - MAX_SHORTFALL_SPREADS * spread
    )
    whole = (bool(seen[0] and plausible[0]), bool(seen[1] and plausible[1]))
    return Footprint(fitted, axes, extent, whole)


def fit_box(
    box7: np.ndarray,
    object_points: np.ndarray,
    ground: GroundPlane,
    prior: ClassPrior,
    config: RefinementConfig,
    silhouette: Silhouette | None = None,
    scan_points: np.ndarray | None = None,
    class_name: str | None = None,
) -> tuple[np.ndarray, Refinement]:
    """The (7,) rect box ``[x, y, z, h, w, l, ry]`` fitted, size included, to the frame's
    (N, 3) rect points above ``ground``, and what was done; ``prior``: the box's class sizes;
    ``silhouette``: the object's camera mask, whose top edge measures its top where the LiDAR
    does not see it; ``scan_points``: the whole (M, 3) rect scan, whose road around the object
    gives its bottom where the road is not the frame's plane (default: the plane);
    ``class_name``: the class, whose joint size distribution (:func:`~.sizes.class_sizes`) and
    measured extents (:data:`EXTENT_MODELS`) are used (default: the normal of ``prior``,
    :data:`UNMEASURED_EDGES`). ``config`` gives the gathering margin, DBSCAN and the minimum
    number of points."""
    box7 = np.asarray(box7, np.float64)
    gathered, kept = gather_points(box7, object_points, prior, config)
    if len(kept) < config.min_points:
        return box7, Refinement(
            False,
            f"too few points: {len(kept)} of {len(gathered)} gathered < refinement min_points "
            f"{config.min_points}",
            points_in=len(gathered),
            points_kept=len(kept),
        )
    model = EXTENT_MODELS.get(class_name, UNMEASURED_EDGES)
    shape = footprint(kept, float(box7[6]), prior, model)
    sizes = ClassSizes.normal(prior) if class_name is None else class_sizes(class_name, prior)
    typical = (prior.hwl_m[2], prior.hwl_m[1])
    reach = float(np.hypot(*typical)) / 2
    bottom = _bottom_y(_centre(shape, typical), reach, ground, scan_points)
    lidar_top = bottom - float(np.quantile(kept[:, 1], TOP_QUANTILE))
    distance = float(np.linalg.norm(shape.extent.mean(axis=1)))
    kernel = sizes.bandwidth_m
    likelihood = _footprint_likelihood(sizes.hwl_m, shape, model, kernel[[2, 1]])
    likelihood *= _height_likelihood(sizes.hwl_m[:, 0], lidar_top, distance, prior, kernel[0])
    if silhouette is not None:
        likelihood *= silhouette.likelihood(_candidates(shape, sizes.hwl_m, bottom), class_name)
    height, width, length = sizes.best_size(likelihood)
    centre = _centre(shape, (length, width))
    fitted = np.array([centre[0], bottom, centre[1], height, width, length, shape.yaw])
    shift = float(np.linalg.norm(centre - box7[[0, 2]]))
    yaw_change = float(wrap_angle(shape.yaw - box7[6]))
    seen = shape.measured
    note = (
        f"fitted to {len(kept)} points: length {'measured' if seen[0] else 'seen in part'}, "
        f"width {'measured' if seen[1] else 'seen in part'}; centre moved {shift:.2f} m"
    )
    applied = not np.allclose(fitted, box7)
    return fitted, Refinement(applied, note, len(gathered), len(kept), yaw_change, shift)


def _object_cluster(gathered: np.ndarray, box7: np.ndarray, config: RefinementConfig) -> np.ndarray:
    """(K,) bool: the DBSCAN cluster of the (K, 3) gathered points with the most points inside
    the (7,) box grown by ``config.box_margin_m`` (the object the box was drawn on)."""
    labels, names, _ = found_clusters(gathered, config.cluster_eps_m, config.cluster_min_samples)
    if not len(names):
        return labels >= 0
    inside = points_in_boxes_rect(gathered, grown_box(box7, config.box_margin_m)[None])[:, 0]
    return labels == names[int(np.argmax([np.sum(inside & (labels == n)) for n in names]))]


def _bottom_y(
    centre: np.ndarray, reach: float, ground: GroundPlane, scan: np.ndarray | None
) -> float:
    """Rect y of the road under the (2,) BEV ``centre``: the median of the scan's points near
    the frame's ``ground`` plane (within :data:`ROAD_BAND_M`) in a ring from ``reach`` to
    ``reach`` + :data:`ROAD_RING_M` around it (the road the object stands on, which a distant
    slope lifts off the plane), the plane's own where fewer than :data:`MIN_ROAD_POINTS`."""
    plane = float(ground.ground_y(centre[:1], centre[1:])[0])
    if scan is None:
        return plane
    distance = np.hypot(scan[:, 0] - centre[0], scan[:, 2] - centre[1])
    ring = scan[(distance > reach) & (distance < reach + ROAD_RING_M)]
    road = ring[np.abs(ground.height(ring)) < ROAD_BAND_M]
    return float(np.median(road[:, 1])) if len(road) >= MIN_ROAD_POINTS else plane


def _gathering_box(box7: np.ndarray, prior: ClassPrior) -> np.ndarray:
    """The (7,) box grown to at least the class's large size (median + 2 spreads) per axis."""
    large = np.asarray(prior.hwl_m) + GATHER_SPREADS * np.asarray(prior.spread_hwl_m)
    grown = box7.copy()
    grown[3:6] = np.maximum(box7[3:6], large)
    return grown


def _fitted_yaw(xz: np.ndarray, yaw: float, prior: ClassPrior) -> float:
    """The heading of the least-squares rectangle's axis nearer ``yaw`` (modulo π) of the (N, 2)
    BEV points, turned to the side of ``yaw``; ``yaw`` itself for a nearly square class."""
    if _nearly_square(prior) or len(xz) < 3:
        return yaw
    axes, _ = fit_rectangle_least_squares(xz, step_deg=YAW_STEP_DEG)
    candidates = [float(np.arctan2(-a[1], a[0])) for a in axes]
    best = min(candidates, key=lambda c: abs((c - yaw + np.pi / 2) % np.pi - np.pi / 2))
    return resolve_heading(best, yaw)


def _nearly_square(prior: ClassPrior) -> bool:
    """Whether the class's footprint is nearly square (:data:`MIN_ASPECT_FOR_YAW`)."""
    _, width, length = prior.hwl_m
    return length < MIN_ASPECT_FOR_YAW * width


def _measured_axes(extent: np.ndarray, sizes: tuple[float, float]) -> tuple[bool, bool]:
    """Whether the sensor at the origin sees whole, along the (length, width) axes of the
    (2, 2) extents, the face that shows that axis: the axis-0 extent is shown by a face normal
    to axis 1, seen where the origin lies beyond it, and whole where the face of the class's
    ``sizes`` (2,) (length, width) spans :data:`MIN_FACE_ANGLE_RAD` from there."""
    near = np.where(extent[:, 0] > 0, extent[:, 0], np.where(extent[:, 1] < 0, -extent[:, 1], 0.0))
    distance = max(float(np.hypot(*extent.mean(axis=1))), 1e-6)
    cosine = near / distance  # of the ray's incidence on the face normal to each axis
    length_seen = sizes[0] * cosine[1] / distance >= MIN_FACE_ANGLE_RAD
    width_seen = sizes[1] * cosine[0] / distance >= MIN_FACE_ANGLE_RAD
    return bool(length_seen), bool(width_seen)


def _centre(shape: Footprint, sizes) -> np.ndarray:
    """(2,) rect BEV centre of the footprint completed to the (length, width) ``sizes`` away
    from the sensor (an extent longer than its size keeps its middle); (N, 2) for (N, 2)
    sizes."""
    return complete_extents(shape.extent, sizes).mean(axis=-1) @ shape.axes


def _candidates(shape: Footprint, hwl: np.ndarray, bottom: float) -> np.ndarray:
    """(N, 7) rect boxes of the footprint completed to each of the (N, 3) sizes, on ``bottom``."""
    centres = _centre(shape, hwl[:, [2, 1]])
    boxes = np.empty((len(hwl), 7))
    boxes[:, [0, 2]] = centres
    boxes[:, 1], boxes[:, 3:6], boxes[:, 6] = bottom, hwl, shape.yaw
    return boxes


def _footprint_likelihood(
    hwl: np.ndarray, shape: Footprint, model: ExtentModel, kernel: np.ndarray
) -> np.ndarray:
    """(N,) likelihood of the footprint's extents given each of the (N, 3) sizes, each a kernel
    of the (2,) (length, width) widths ``kernel``: a measured extent is the size plus the
    ``model``'s excess, normal of its spread, or, for the share of faces an occluder cuts, any
    part of it; an extent not seen whole is at most that (a normal's tail: what is seen is part
    of the object)."""
    likelihood = np.ones(len(hwl))
    for axis, column in enumerate((2, 1)):
        span = shape.extent[axis, 1] - shape.extent[axis, 0]
        size = hwl[:, column] + model.excess_m[axis]
        sigma = math.hypot(model.sigma_m[axis], kernel[axis])
        z = (span - size) / sigma
        part = 0.5 * erfc(z / SQRT2)
        if shape.measured[axis]:
            cut = model.cut_share[axis]
            whole = np.exp(-0.5 * z * z) / (sigma * math.sqrt(2 * math.pi))
            likelihood *= (1 - cut) * whole + cut * part / np.maximum(size, 1e-3)
        else:
            likelihood *= part
    return likelihood


def _height_likelihood(
    heights: np.ndarray,
    extent: float,
    distance: float,
    prior: ClassPrior,
    kernel: float,
) -> np.ndarray:
    """(N,) likelihood of what the LiDAR sees of the object's top given each of the (N,)
    ``heights``, each a kernel ``kernel`` wide (metres): the points' vertical ``extent`` above
    the ground at ``distance`` from the sensor. The LiDAR top is short of the roof by half a
    beam step at that range (uncertain by a step's uniform spread and the
    range noise); it is a measurement only where plausible for a whole object: far too short,
    the roof was not seen (glass, or a roof near the sensor's height met at grazing incidence)
    and it is a lower bound; far too tall, something above was merged and it is no evidence."""
    median, spread = prior.hwl_m[0], prior.spread_hwl_m[0]
    step = distance * math.tan(BEAM_STEP_RAD)
    observed = extent + step / 2
    sigma = math.hypot(step / math.sqrt(12), RANGE_SIGMA_M, kernel)
    likelihood = np.ones(len(heights))
    if observed < median - MAX_SHORTFALL_SPREADS * spread:
        likelihood = 0.5 * erfc((extent - heights) / (sigma * SQRT2))
    elif extent <= median + MAX_EXCESS_SPREADS * spread:
        likelihood = np.exp(-0.5 * ((observed - heights) / sigma) ** 2)
    return likelihood
