"""Step 4, decisions: what each matched pair and each unmatched input becomes.

* matched pair → the LiDAR box (its geometry and class), the combined score, and the 2D box of
  the LiDAR box (its projection) or, for the classes of ``camera_box2d_classes`` seen as such by
  the camera, the camera's box;
* unmatched LiDAR box → *rescued* when ``s_lidar ≥ rescue_min_score`` (``rescue_occluded_min_score``
  where the camera could not see it: :mod:`~fusion_core.fusion.visibility`), else dropped;
* unmatched camera object → *override* when ``s_cam ≥ override_min_score``: a box fitted to its
  lifted cluster with the class size prior when it has 3D support, else a pseudo-3D box from the
  priors (:mod:`~fusion_core.fusion.pseudo3d`), keeping its 2D box; else dropped.

A kept input becomes a :class:`Draft` (refinement still to come), a dropped one a
:class:`~fusion_core.model.Candidate` whose reason gives the numbers that decided it.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from fusion_core.config import DecisionConfig, FusionConfig
from fusion_core.fusion.combination import combine_scores
from fusion_core.fusion.growth import WholeScan, grow_cluster
from fusion_core.fusion.lifting import LiftedObject
from fusion_core.fusion.matching import Match
from fusion_core.fusion.points_in_view import PointsInView
from fusion_core.fusion.priors import ClassPrior
from fusion_core.fusion.pseudo3d import pseudo3d_box
from fusion_core.fusion.refine import fit_center_bev, principal_yaw, resolve_heading
from fusion_core.fusion.visibility import Visibility
from fusion_core.model import Boxes3D, Calibration, Candidate, Detections2D, Provenance, Rule

#: stands for the unmatched reason in an override made before the matching gives it
#: (:func:`with_unmatched_reason` fills it in)
UNMATCHED = "<unmatched>"


@dataclass(frozen=True, slots=True)
class Draft:
    """A fused object before refinement.

    ``box7``: (7,) rect ``[x, y, z, h, w, l, ry]``; ``box2d``: (4,) image box: the camera's, the
    LiDAR source's, or NaN (where the source gave none) to project it from the final 3D box.
    """

    class_name: str
    score: float
    box7: np.ndarray
    box2d: np.ndarray
    provenance: Provenance


def matched(
    match: Match,
    detections: Detections2D,
    boxes: Boxes3D,
    lifted: LiftedObject,
    config: DecisionConfig,
) -> Draft:
    """The fused object of a matched pair: LiDAR geometry, combined score, and the LiDAR box's
    2D box unless the camera's fits its class better (``camera_box2d_classes``)."""
    camera_score = float(detections.score[match.camera])
    lidar_score = float(boxes.score[match.lidar])
    score = combine_scores(camera_score, lidar_score, config.score_rule)
    camera_class = str(detections.class_name[match.camera])
    lidar_class = str(boxes.class_name[match.lidar])
    detail = _lifted_detail(lifted)
    if camera_class != lidar_class:
        detail += f"; camera class {camera_class} matched as the LiDAR's {lidar_class}"
    provenance = Provenance(
        Rule.MATCHED,
        score,
        camera_index=match.camera,
        camera_score=camera_score,
        camera_class=camera_class,
        lidar_index=match.lidar,
        lidar_score=lidar_score,
        match_distance_m=match.distance_m,
        lifted_points=lifted.point_count,
        lifted_center=_as_tuple(lifted.center),
        detail=detail,
    )
    camera_box = camera_class == lidar_class and lidar_class in config.camera_box2d_classes
    box2d = detections.xyxy[match.camera] if camera_box else boxes.box2d[match.lidar]
    return Draft(lidar_class, score, boxes.array7[match.lidar], box2d, provenance)


def rescue(
    index: int,
    boxes: Boxes3D,
    config: DecisionConfig,
    visibility: Visibility | None = None,
    forced: bool = False,
) -> Draft | Candidate:
    """An unmatched LiDAR box: kept when confident enough, else a dropped candidate.

    Where ``visibility`` says the camera could not see the box (hidden by at least
    ``hidden_min_fraction`` or lower than ``camera_min_height_px``), the lower
    ``rescue_occluded_min_score`` applies instead of ``rescue_min_score``. ``forced``: the box
    is wanted whatever its score and the ``rescue`` switch (the ranking of every candidate).
    """
    name, score = str(boxes.class_name[index]), float(boxes.score[index])
    if not config.rescue and not forced:
        return Candidate("lidar", index, name, score, "unmatched and rescue is disabled")
    key, threshold = rescue_threshold(config, visibility)
    seen = ""
    if visibility is not None:
        unseen = not camera_could_see(visibility, config)
        seen = (
            f"{'not ' if unseen else ''}seen by the camera: {visibility.describe()} "
            f"(hidden_min_fraction {config.hidden_min_fraction}, camera_min_height_px "
            f"{config.camera_min_height_px:g})"
        )
    if score < threshold and not forced:
        return Candidate(
            "lidar",
            index,
            name,
            score,
            f"unmatched: lidar score {score:.2f} < {key} {threshold:.2f}"
            + (f"; {seen}" if seen else ""),
        )
    comparison = ">=" if score >= threshold else "<"
    detail = f"lidar score {score:.2f} {comparison} {key} {threshold:.2f}" + (
        f"; {seen}" if seen else ""
    )
    provenance = Provenance(
        Rule.RESCUED, score, lidar_index=index, lidar_score=score, detail=detail
    )
    return Draft(name, score, boxes.array7[index], boxes.box2d[index], provenance)


def camera_could_see(visibility: Visibility, config: DecisionConfig) -> bool:
    """Whether a box of this ``visibility`` was in the camera's view: hidden by less than
    ``hidden_min_fraction`` and at least ``camera_min_height_px`` tall."""
    return (
        visibility.hidden_fraction < config.hidden_min_fraction
        and visibility.height_px >= config.camera_min_height_px
    )


def rescue_threshold(
    config: DecisionConfig, visibility: Visibility | None = None
) -> tuple[str, float]:
    """The (key, value) of the score an unmatched LiDAR box needs to be rescued:
    ``rescue_occluded_min_score`` where the camera could not see it, else ``rescue_min_score``."""
    if visibility is not None and not camera_could_see(visibility, config):
        return "rescue_occluded_min_score", config.rescue_occluded_min_score
    return "rescue_min_score", config.rescue_min_score


def override(
    index: int,
    detections: Detections2D,
    lifted: LiftedObject,
    prior: ClassPrior,
    in_view: PointsInView,
    calib: Calibration,
    image_shape: tuple[int, int],
    config: FusionConfig,
    unmatched_reason: str,
    scan: WholeScan | None = None,
    forced: bool = False,
) -> Draft | Candidate:
    """An unmatched camera object: a 3D box from visual data when confident enough, else a
    dropped candidate (``unmatched_reason`` says why no LiDAR box took it). ``forced``: an
    annotator asks for the box, whatever the camera score and the ``override`` switch.

    ``scan``: the frame's whole scan, to grow the lifted cluster in
    (:func:`~fusion_core.fusion.growth.grow_cluster`); the cluster is fitted as lifted
    without it. An object cut by the image border whose cluster
    stays smaller than its class can show is skipped."""
    refusal = override_refusal(index, detections, config.decisions, unmatched_reason, forced)
    if refusal is not None:
        return refusal
    name, score = str(detections.class_name[index]), float(detections.score[index])
    if lifted.supported:
        grown = _grown_cluster(index, detections, lifted, prior, image_shape, config, scan)
        if isinstance(grown, str):
            return Candidate("camera", index, name, score, f"{unmatched_reason}; {grown}")
        cluster, growth = grown
        box7, detail = cluster_box(cluster, prior, in_view, config)
        rule = Rule.OVERRIDE_CLUSTER
        detail = f"{unmatched_reason}; {detail}{growth}"
    else:
        mask = None if detections.mask is None else detections.mask[index]
        box7, detail = pseudo3d_box(
            detections.xyxy[index], mask, prior, calib, in_view.ground, image_shape, config.pseudo3d
        )
        rule = Rule.OVERRIDE_PRIOR
        detail = f"{lifted.reason}; {detail}"
    provenance = Provenance(
        rule,
        score,
        camera_index=index,
        camera_score=score,
        camera_class=name,
        lifted_points=lifted.point_count,
        lifted_center=_as_tuple(lifted.center),
        detail=detail,
    )
    return Draft(name, score, box7, detections.xyxy[index], provenance)


def override_refusal(
    index: int,
    detections: Detections2D,
    config: DecisionConfig,
    unmatched_reason: str,
    forced: bool = False,
) -> Candidate | None:
    """The dropped candidate of unmatched camera row ``index`` when no override box is to be
    made for it (override disabled, or its score below ``override_min_score``; never when
    ``forced``), else None."""
    name, score = str(detections.class_name[index]), float(detections.score[index])
    if forced or (config.override and score >= config.override_min_score):
        return None
    why = (
        "override is disabled"
        if not config.override
        else f"camera score {score:.2f} < override_min_score {config.override_min_score:.2f}"
    )
    return Candidate("camera", index, name, score, f"{unmatched_reason}; {why}")


def with_unmatched_reason(decision: Draft | Candidate, unmatched_reason: str) -> Draft | Candidate:
    """An override made with the :data:`UNMATCHED` placeholder as its unmatched reason, with
    ``unmatched_reason`` in its place: what :func:`override` makes with that reason."""
    if isinstance(decision, Candidate):
        return replace(decision, reason=decision.reason.replace(UNMATCHED, unmatched_reason))
    detail = decision.provenance.detail.replace(UNMATCHED, unmatched_reason)
    return replace(decision, provenance=replace(decision.provenance, detail=detail))


def _grown_cluster(
    index: int,
    detections: Detections2D,
    lifted: LiftedObject,
    prior: ClassPrior,
    image_shape: tuple[int, int],
    config: FusionConfig,
    scan: WholeScan | None,
) -> tuple[np.ndarray, str] | str:
    """The (K, 3) rect cluster an override box is fitted to (the lifted one, grown in ``scan``
    when ``override_grow``) and a note on the growth; or, for an object cut by the image border
    whose grown cluster stays narrower than its class, why it is skipped."""
    decisions = config.decisions
    if not decisions.override_grow or scan is None:
        return lifted.points_rect, ""
    grown = grow_cluster(
        lifted.points_rect,
        scan,
        prior,
        config.lifting.cluster_eps_m,
        config.lifting.cluster_min_samples,
    )
    growth = f"; {grown.note}"
    least = decisions.override_cut_min_side_fraction * prior.hwl_m[1]
    cut = _cut_by_border(detections.xyxy[index], image_shape, config)
    if cut and grown.largest_side_m < least:
        return (
            f"cut by the image border and poorly observed: cluster side "
            f"{grown.largest_side_m:.2f} m < override_cut_min_side_fraction x class width "
            f"{least:.2f} m{growth}"
        )
    return grown.points_rect, growth


def cluster_box(
    cluster_rect: np.ndarray, prior: ClassPrior, in_view: PointsInView, config: FusionConfig
) -> tuple[np.ndarray, str]:
    """The (7,) rect box of the class size ``prior`` fitted to a lifted (K, 3) cluster, standing
    on the ground, and how its yaw was chosen."""
    h, w, length = prior.hwl_m
    xz = cluster_rect[:, [0, 2]]
    default_yaw = config.pseudo3d.rotation_y_rad
    yaw, elongation = principal_yaw(xz, w) if len(xz) >= 3 else (default_yaw, 1.0)
    if elongation >= config.refinement.min_elongation:
        yaw = resolve_heading(yaw, default_yaw)
        how = f"yaw from PCA (elongation {elongation:.1f})"
    else:
        yaw = default_yaw
        how = f"default yaw (elongation {elongation:.1f} < {config.refinement.min_elongation})"
    x, z = fit_center_bev(xz, yaw, w, length)
    y = float(in_view.ground.ground_y(np.array([x]), np.array([z]))[0])
    box7 = np.array([x, y, z, h, w, length, yaw])
    return box7, f"{prior_name(prior)} fitted to {len(xz)} lifted points; {how}"


def _cut_by_border(xyxy: np.ndarray, image_shape: tuple[int, int], config: FusionConfig) -> bool:
    """Whether a (4,) image box touches the image's left, right or bottom border."""
    height, width = image_shape
    margin = config.pseudo3d.border_margin_px
    return bool(xyxy[0] <= margin or xyxy[2] >= width - margin or xyxy[3] >= height - margin)


def prior_name(prior: ClassPrior) -> str:
    h, w, length = prior.hwl_m
    return f"size prior {h:.2f} x {w:.2f} x {length:.2f} m"


def _lifted_detail(lifted: LiftedObject) -> str:
    near, far = lifted.depth_range_m
    return (
        f"lifted {lifted.point_count} points, depth {near:.1f}-{far:.1f} m; centre pushed "
        f"back {lifted.correction_m:.2f} m along the ray"
    )


def _as_tuple(center: np.ndarray | None) -> tuple[float, float, float] | None:
    return None if center is None else tuple(float(v) for v in center)
