"""``fuse(frame, dets2d, boxes3d, config) -> FusionResult``: the decision fusion of one frame.

LiDAR scores calibrated (where the config says how) → points in view (ground removed) → lift
each camera detection → match to the LiDAR boxes → matched / rescue (by how well the camera
could see the box) / override (its cluster grown in the whole scan) → refine every fused box.
Every output carries its :class:`~fusion_core.model.Provenance` and every input that does not
make it a :class:`~fusion_core.model.Candidate` with the reason.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from fusion_core.config import FusionConfig
from fusion_core.errors import ConfigError
from fusion_core.fusion.decisions import Draft, matched, override, rescue
from fusion_core.fusion.growth import WholeScan
from fusion_core.fusion.lifting import LiftedObject, lift
from fusion_core.fusion.matching import Match, match_objects
from fusion_core.fusion.points_in_view import PointsInView, points_in_view
from fusion_core.fusion.priors import ClassPrior, load_class_priors
from fusion_core.fusion.refine import refine_box
from fusion_core.fusion.visibility import Occluder, box_visibility
from fusion_core.geometry import alpha_from_rotation_y, bev_iou, project_boxes_to_image
from fusion_core.model import (
    Boxes3D,
    Candidate,
    Detections2D,
    Frame,
    FusedObject,
    FusionResult,
    Refinement,
)


def fuse(
    frame: Frame, dets2d: Detections2D, boxes3d: Boxes3D, config: FusionConfig | None = None
) -> FusionResult:
    """Fuse one frame's camera detections with its LiDAR boxes (rect frame)."""
    config = config or FusionConfig()
    priors = class_priors(config)
    boxes3d = calibrated(boxes3d, config)
    lidar_boxes7, lidar_centers = boxes3d.array7, boxes3d.center  # (M, 7), (M, 3) rect
    in_view = points_in_view(frame, config.lifting)
    dropped: list[Candidate] = []
    camera_rows = _fused_rows("camera", dets2d.class_name, dets2d.score, config, dropped)
    lidar_rows = _fused_rows("lidar", boxes3d.class_name, boxes3d.score, config, dropped)
    lifted = {
        i: lift(in_view, dets2d, i, priors[str(dets2d.class_name[i])], config.lifting)
        for i in camera_rows
    }
    supported = np.array([i for i in camera_rows if lifted[i].supported], np.int64)
    matches, distances = match_objects(
        supported,
        np.array([lifted[i].center for i in supported]).reshape(-1, 3),
        dets2d.class_name[supported],
        lidar_rows,
        lidar_centers[lidar_rows],
        boxes3d.class_name[lidar_rows],
        config.matching,
    )
    drafts = [matched(m, dets2d, boxes3d, lifted[m.camera], config.decisions) for m in matches]
    matched_lidar = {m.lidar for m in matches}
    matched_camera = {m.camera for m in matches}
    occluders = _occluders(dets2d, lifted, matches, lidar_centers)
    for j in lidar_rows:
        if j not in matched_lidar:
            seen = box_visibility(lidar_boxes7[j], occluders, frame.calib.P2, frame.image_shape)
            _keep(rescue(int(j), boxes3d, config.decisions, seen), drafts, dropped)
    scan = WholeScan(
        frame.points_velo, frame.calib, in_view.ground, config.lifting.ground_clearance_m
    )
    distance_row = {int(i): row for row, i in enumerate(supported)}
    for i in camera_rows:
        if i in matched_camera:
            continue
        lifted_i, prior = lifted[i], priors[str(dets2d.class_name[i])]
        reason = (
            _unmatched_reason(distances[distance_row[int(i)]], config)
            if lifted_i.supported
            else lifted_i.reason
        )
        decision = override(
            int(i),
            dets2d,
            lifted_i,
            prior,
            in_view,
            frame.calib,
            frame.image_shape,
            config,
            reason,
            scan,
        )
        if isinstance(decision, Draft):
            decision = _unless_overlapping(decision, drafts, config)
        _keep(decision, drafts, dropped)
    objects = tuple(_finish(k, draft, in_view, frame, config) for k, draft in enumerate(drafts))
    return FusionResult(frame.frame_id, objects, tuple(dropped))


def _occluders(
    dets2d: Detections2D,
    lifted: dict[int, LiftedObject],
    matches: list[Match],
    lidar_centers: np.ndarray,
) -> list[Occluder]:
    """What the camera saw, at its distance: matched objects at their LiDAR box's range (the
    (M, 3) rect ``lidar_centers``), the other lifted camera objects at their lifted centre's;
    mask where there is one."""
    centers = {m.camera: lidar_centers[m.lidar] for m in matches}
    for i, object_ in lifted.items():
        if object_.supported and i not in centers:
            centers[i] = object_.center
    masks = dets2d.mask
    return [
        Occluder(
            float(np.hypot(*center[[0, 2]])),
            dets2d.xyxy[i],
            None if masks is None else masks[i],
        )
        for i, center in centers.items()
    ]


def calibrated(boxes: Boxes3D, config: FusionConfig) -> Boxes3D:
    """The LiDAR boxes with their scores mapped to probabilities by the config's calibration."""
    knots = np.array(config.decisions.lidar_score_calibration, np.float64).reshape(-1, 2)
    if not len(knots):
        return boxes
    return replace(boxes, score=np.interp(boxes.score, knots[:, 0], knots[:, 1]))


def class_priors(config: FusionConfig) -> dict[str, ClassPrior]:
    """The class size priors of ``config``, checked to cover every fused class."""
    priors = load_class_priors(config.class_priors)
    missing = [c for c in config.decisions.classes if c not in priors]
    if missing:
        raise ConfigError(f"{config.class_priors}: no size prior for class {missing[0]!r}")
    return priors


def _fused_rows(
    stream: str,
    class_name: np.ndarray,
    score: np.ndarray,
    config: FusionConfig,
    dropped: list[Candidate],
) -> np.ndarray:
    """(K,) rows of a stream whose class fusion handles; the others go to ``dropped``."""
    classes = config.decisions.classes
    rows = []
    for i, name in enumerate(class_name):
        if str(name) in classes:
            rows.append(i)
        else:
            dropped.append(
                Candidate(
                    stream,
                    i,
                    str(name),
                    float(score[i]),
                    f"class {name!r} is not fused ({', '.join(classes)})",
                )
            )
    return np.array(rows, np.int64)


def _unmatched_reason(distances: np.ndarray, config: FusionConfig) -> str:
    """Why a lifted camera object found no LiDAR box, from its row of centre distances."""
    limit = config.matching.match_distance_m
    if not np.isfinite(distances).any():
        return "unmatched: no LiDAR box of a compatible class"
    nearest = float(distances[np.isfinite(distances)].min())
    if nearest > limit:
        return f"unmatched: nearest compatible LiDAR box {nearest:.2f} m > match_distance_m {limit}"
    return (
        f"unmatched: the compatible LiDAR boxes within match_distance_m {limit} "
        "went to nearer camera objects"
    )


def _unless_overlapping(
    draft: Draft, drafts: list[Draft], config: FusionConfig
) -> Draft | Candidate:
    """An override box overlapping a fused object is that object seen again: a candidate."""
    limit = config.decisions.override_max_overlap_iou
    if not drafts:
        return draft
    overlap = bev_iou(draft.box7[None], np.array([d.box7 for d in drafts]))[0]
    worst = int(np.argmax(overlap))
    if overlap[worst] <= limit:
        return draft
    other = drafts[worst].provenance
    return Candidate(
        "camera",
        draft.provenance.camera_index,
        draft.class_name,
        draft.score,
        f"{draft.provenance.rule} box overlaps the {other.rule} {drafts[worst].class_name} "
        f"(BEV IoU {overlap[worst]:.2f} > override_max_overlap_iou {limit})",
    )


def _keep(decision: Draft | Candidate, drafts: list[Draft], dropped: list[Candidate]) -> None:
    (drafts if isinstance(decision, Draft) else dropped).append(decision)


def _finish(
    object_id: int, draft: Draft, in_view: PointsInView, frame: Frame, config: FusionConfig
) -> FusedObject:
    """The fused object of a draft: refined, with alpha and its 2D box."""
    if config.refinement.enabled:
        box7, refinement = refine_box(draft.box7, in_view.object_points, config.refinement)
    else:
        box7, refinement = draft.box7, Refinement(False, "refinement is disabled")
    box2d = draft.box2d
    if not draft.keep_box2d and (refinement.applied or not np.isfinite(box2d).all()):
        box2d = project_boxes_to_image(box7[None], frame.calib.P2, frame.image_shape)[0]
    box = Boxes3D.create(
        [draft.class_name],
        box7[:3],
        box7[3:6],
        box7[6:7],
        score=[draft.score],
        box2d=box2d[None],
        alpha=alpha_from_rotation_y(box7[6:7], box7[None, :3]),
    )
    return FusedObject(object_id, box, replace(draft.provenance, refinement=refinement))
