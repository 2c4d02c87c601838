"""``fuse(frame, dets2d, boxes3d, config) -> FusionResult``: the decision fusion of one frame.

LiDAR scores calibrated (where the config says how) → points in view → lift each camera detection →
match to the LiDAR boxes → matched / rescue (by how well the camera could see the box) /
override (its cluster grown in the whole scan) → refine every fused box. Every output carries
its :class:`~fusion_core.model.Provenance` and every input that does not make it a
:class:`~fusion_core.model.Candidate` with the reason. Every candidate object, kept or not, is
also ranked by its fused probability (:meth:`FrameFusion.ranking`).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from fusion_core.config import FusionConfig
from fusion_core.errors import ConfigError
from fusion_core.fusion.decisions import (
    UNMATCHED,
    Draft,
    camera_could_see,
    matched,
    override,
    override_refusal,
    rescue,
    with_unmatched_reason,
)
from fusion_core.fusion.fit import Silhouette, fit_box
from fusion_core.fusion.growth import WholeScan
from fusion_core.fusion.lifting import LiftedObject, lift
from fusion_core.fusion.matching import Match, match_objects
from fusion_core.fusion.points_in_view import points_in_view
from fusion_core.fusion.priors import ClassPrior, load_class_priors
from fusion_core.fusion.probability import load_rates, unconfirmed_probability
from fusion_core.fusion.refine import refine_box
from fusion_core.fusion.visibility import Occluder, Visibility, box_visibility
from fusion_core.geometry import alpha_from_rotation_y, bev_iou, project_boxes_to_image
from fusion_core.model import (
    Boxes3D,
    Candidate,
    Detections2D,
    Frame,
    FusedObject,
    FusionResult,
    RankedCandidate,
    Refinement,
    Rule,
)


def fuse(
    frame: Frame, dets2d: Detections2D, boxes3d: Boxes3D, config: FusionConfig | None = None
) -> FusionResult:
    """Fuse one frame's camera detections with its LiDAR boxes (rect frame)."""
    return decide(FrameFusion(frame, dets2d, boxes3d, config or FusionConfig()))


def decide(fusion: FrameFusion, with_ranking: bool = True) -> FusionResult:
    """Every decision of one frame, made with ``fusion``'s methods under ``fusion.config``: a
    :class:`FrameFusion`, or an object with its attributes and methods that answers them from a
    record (:mod:`~fusion_core.fusion.recorded`); and, ``with_ranking``, the ranking of every
    candidate (:meth:`FrameFusion.ranking`)."""
    config, dets2d = fusion.config, fusion.detections
    dropped = list(fusion.unfused)
    supported = np.array([i for i in fusion.camera_rows if fusion.lifted[i].supported], np.int64)
    matches, distances = match_objects(
        supported,
        np.array([fusion.lifted[i].center for i in supported]).reshape(-1, 3),
        dets2d.class_name[supported],
        fusion.lidar_rows,
        fusion.boxes.center[fusion.lidar_rows],
        fusion.boxes.class_name[fusion.lidar_rows],
        config.matching,
    )
    drafts = [fusion.matched(m) for m in matches]
    matched_lidar = {m.lidar for m in matches}
    matched_camera = {m.camera for m in matches}
    occluders = fusion.occluders(matches)
    for j in fusion.lidar_rows:
        if j not in matched_lidar:
            _keep(fusion.rescue(int(j), occluders), drafts, dropped)
    distance_row = {int(i): row for row, i in enumerate(supported)}
    for i in fusion.camera_rows:
        if i in matched_camera:
            continue
        lifted_i = fusion.lifted[i]
        reason = (
            _unmatched_reason(distances[distance_row[int(i)]], config)
            if lifted_i.supported
            else lifted_i.reason
        )
        decision = fusion.override(int(i), reason)
        if isinstance(decision, Draft):
            decision = unless_overlapping(
                decision,
                np.array([d.box7 for d in drafts]).reshape(-1, 7),
                [f"{d.provenance.rule} {d.class_name}" for d in drafts],
                config,
            )
        _keep(decision, drafts, dropped)
    objects = tuple(fusion.finish(k, draft) for k, draft in enumerate(drafts))
    if not with_ranking:
        return FusionResult(fusion.frame.frame_id, objects, tuple(dropped))
    ranked = fusion.ranking(objects, drafts, matched_camera, matched_lidar, occluders)
    return FusionResult(fusion.frame.frame_id, objects, tuple(dropped), ranked)


class FrameFusion:
    """One frame's inputs made ready for the decisions, and the decisions on single inputs.

    ``boxes``: the LiDAR boxes (rect) with their scores calibrated; ``in_view``: the points in
    view; ``lifted``: every camera detection of a fused class (rows ``camera_rows``) lifted into
    3D; ``lidar_rows``: the LiDAR boxes of a fused class; ``unfused``: the inputs of other
    classes, as dropped candidates. :func:`fuse` decides every input with these methods; a
    review re-decides single inputs (an annotator's unmatch, match or added box) with the same.
    """

    def __init__(self, frame: Frame, dets2d: Detections2D, boxes3d: Boxes3D, config: FusionConfig):
        self.frame, self.detections, self.config = frame, dets2d, config
        self.priors = class_priors(config)
        self.boxes = calibrated(boxes3d, config)
        self.in_view = points_in_view(frame, config.lifting)
        unfused: list[Candidate] = []
        self.camera_rows = _fused_rows("camera", dets2d.class_name, dets2d.score, config, unfused)
        self.lidar_rows = _fused_rows(
            "lidar", self.boxes.class_name, self.boxes.score, config, unfused
        )
        self.unfused = tuple(unfused)
        self.lifted: dict[int, LiftedObject] = {
            int(i): lift(
                self.in_view, dets2d, i, self.priors[str(dets2d.class_name[i])], config.lifting
            )
            for i in self.camera_rows
        }
        self.scan = WholeScan(
            frame.points_velo, frame.calib, self.in_view.ground, config.lifting.ground_clearance_m
        )
        self._refined: dict[bytes, tuple[np.ndarray, Refinement]] = {}
        self._overrides: dict[int, Draft | Candidate] = {}
        self._reasoned: dict[tuple[int, str], Draft | Candidate] = {}

    def matched(self, match: Match) -> Draft:
        """The draft of a matched pair (camera row, LiDAR row)."""
        return matched(
            match, self.detections, self.boxes, self.lifted[match.camera], self.config.decisions
        )

    def occluders(self, matches: list[Match]) -> list[Occluder]:
        """What the camera saw, at its distance, given the frame's ``matches``."""
        return _occluders(self.detections, self.lifted, matches, self.boxes.center)

    def visibility(self, lidar: int, occluders: list[Occluder]) -> Visibility:
        """How well the camera, whose view ``occluders`` describe, could see LiDAR row
        ``lidar``."""
        frame = self.frame
        return box_visibility(
            self.boxes.array7[lidar], occluders, frame.calib.P2, frame.image_shape
        )

    def rescue(self, lidar: int, occluders: list[Occluder]) -> Draft | Candidate:
        """LiDAR row ``lidar`` left unmatched: rescued by its score and how well the camera, whose
        view ``occluders`` describe, could see it; or dropped."""
        return rescue(lidar, self.boxes, self.config.decisions, self.visibility(lidar, occluders))

    def override(
        self, camera: int, unmatched_reason: str, forced: bool = False
    ) -> Draft | Candidate:
        """Camera row ``camera`` left unmatched (``unmatched_reason`` says why): an override box
        when confident enough (or ``forced``: an annotator's request), or dropped. Overlaps with
        other objects are not checked here (:func:`unless_overlapping`). The box is made once
        per row (:meth:`forced_override`), its texts once per reason."""
        decisions = self.config.decisions
        refusal = override_refusal(camera, self.detections, decisions, unmatched_reason, forced)
        if refusal is not None:
            return refusal
        key = (camera, unmatched_reason)
        if key not in self._reasoned:
            self._reasoned[key] = with_unmatched_reason(
                self.forced_override(camera), unmatched_reason
            )
        return self._reasoned[key]

    def forced_override(self, camera: int) -> Draft | Candidate:
        """The override of camera row ``camera`` made ``forced``, its unmatched reason left as
        :data:`~fusion_core.fusion.decisions.UNMATCHED`: a :class:`Draft`, or the
        :class:`Candidate` of an object too poorly observed for a box; made once per row."""
        if camera not in self._overrides:
            frame = self.frame
            self._overrides[camera] = override(
                camera,
                self.detections,
                self.lifted[camera],
                self.priors[str(self.detections.class_name[camera])],
                self.in_view,
                frame.calib,
                frame.image_shape,
                self.config,
                UNMATCHED,
                self.scan,
                forced=True,
            )
        return self._overrides[camera]

    def finish(self, object_id: int, draft: Draft) -> FusedObject:
        """The fused object of a draft: refined, with alpha and its 2D box."""
        refined = self.refined(draft.box7, draft.class_name)
        return _finish(object_id, draft, refined, self.frame, self.config)

    def refined(self, box7: np.ndarray, class_name: str) -> tuple[np.ndarray, Refinement]:
        """A (7,) rect draft box of ``class_name`` re-fitted to its points (its size too with
        ``refinement.fit_size``, for a class with a size prior: :func:`~.fit.fit_box` with the
        box's own camera mask, :meth:`~.fit.Silhouette.covering`, and the road around it), and
        how (as it is when refinement is disabled); computed once per box."""
        key = np.asarray(box7, np.float64).tobytes()
        if key not in self._refined:
            refinement = self.config.refinement
            points = self.in_view.object_points
            prior = self.priors.get(class_name)
            if refinement.enabled and refinement.fit_size and prior is not None:
                silhouette = Silhouette.covering(
                    box7,
                    class_name,
                    self.detections,
                    self.frame.calib.P2,
                    self.config.pseudo3d.edge_sigma_px,
                )
                self._refined[key] = fit_box(
                    box7,
                    points,
                    self.in_view.ground,
                    prior,
                    refinement,
                    silhouette,
                    self.in_view.points_rect,
                    class_name,
                )
            elif refinement.enabled:
                self._refined[key] = refine_box(box7, points, refinement)
            else:
                self._refined[key] = (box7, Refinement(False, "refinement is disabled"))
        return self._refined[key]

    def ranking(
        self,
        objects: tuple[FusedObject, ...],
        drafts: list[Draft],
        matched_camera: set[int],
        matched_lidar: set[int],
        occluders: list[Occluder],
    ) -> tuple[RankedCandidate, ...]:
        """Every candidate object of the frame with its fused probability
        (:mod:`~fusion_core.fusion.probability`), most probable first: the kept ``objects``
        (made from ``drafts``) with their boxes, and each unmatched input they leave out with the
        box its rule would give it. An unmatched camera object whose box cannot be made or
        overlaps a kept object (that object seen again) is no candidate of its own; the boxes
        of the others are not refined (refinement is part of the decisions)."""
        camera_rates, lidar_rates = (
            load_rates(self.config.camera_rates),
            load_rates(self.config.lidar_rates),
        )
        decisions = self.config.decisions
        kept_lidar = {o.provenance.lidar_index for o in objects}
        kept_camera = {o.provenance.camera_index for o in objects}
        visibility = {int(j): self.visibility(int(j), occluders) for j in self.lidar_rows}
        views = {j: camera_could_see(seen, decisions) for j, seen in visibility.items()}
        supports = {i: lifted.supported for i, lifted in self.lifted.items()}

        def ranked(obj: FusedObject, object_id: int | None) -> RankedCandidate:
            p = obj.provenance
            camera_view = None if p.lidar_index is None else views[p.lidar_index]
            lidar_view = None if p.camera_index is None else supports[p.camera_index]
            if p.rule == Rule.MATCHED:
                probability = p.fused_score
            elif p.lidar_index is not None:
                probability = unconfirmed_probability(
                    p.lidar_score, obj.class_name, camera_view, camera_rates
                )
            else:
                probability = unconfirmed_probability(
                    p.camera_score, obj.class_name, lidar_view, lidar_rates
                )
            box = replace(obj.box, score=np.array([probability]))
            return RankedCandidate(
                box, object_id, p.camera_index, p.lidar_index, camera_view, lidar_view
            )

        candidates = [ranked(obj, obj.object_id) for obj in objects]
        extra = [
            rescue(j, self.boxes, decisions, seen, forced=True)
            for j, seen in visibility.items()
            if j not in matched_lidar and j not in kept_lidar
        ]
        others = np.array([d.box7 for d in drafts]).reshape(-1, 7)
        names = [f"{d.provenance.rule} {d.class_name}" for d in drafts]
        for i in self.camera_rows:
            if i in matched_camera or i in kept_camera:
                continue
            draft = self.override(int(i), "unmatched", forced=True)
            if isinstance(draft, Draft):
                extra.append(unless_overlapping(draft, others, names, self.config))
        unrefined = Refinement(False, "not refined: a candidate the decisions leave out")
        candidates += [
            ranked(_finish(-1, draft, (draft.box7, unrefined), self.frame, self.config), None)
            for draft in extra
            if isinstance(draft, Draft)
        ]
        return tuple(sorted(candidates, key=lambda c: -c.probability))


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
                    f"class {str(name)!r} is not fused ({', '.join(classes)})",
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


def unless_overlapping(
    draft: Draft, others_box7: np.ndarray, other_names: list[str], config: FusionConfig
) -> Draft | Candidate:
    """An override ``draft`` overlapping one of the frame's other objects ((K, 7) rect boxes,
    named like "matched Car") by more than ``override_max_overlap_iou`` is that object seen
    again: a candidate."""
    limit = config.decisions.override_max_overlap_iou
    if not len(others_box7):
        return draft
    overlap = bev_iou(draft.box7[None], others_box7)[0]
    worst = int(np.argmax(overlap))
    if overlap[worst] <= limit:
        return draft
    return Candidate(
        "camera",
        draft.provenance.camera_index,
        draft.class_name,
        draft.score,
        f"{draft.provenance.rule} box overlaps the {other_names[worst]} "
        f"(BEV IoU {overlap[worst]:.2f} > override_max_overlap_iou {limit})",
    )


def _keep(decision: Draft | Candidate, drafts: list[Draft], dropped: list[Candidate]) -> None:
    (drafts if isinstance(decision, Draft) else dropped).append(decision)


def _finish(
    object_id: int,
    draft: Draft,
    refined: tuple[np.ndarray, Refinement],
    frame: Frame,
    config: FusionConfig,
) -> FusedObject:
    """The fused object of a draft, given its ``refined`` box: with alpha and its 2D box: the
    draft's (the camera's or the LiDAR source's, :func:`~fusion_core.fusion.decisions.matched`),
    or where that is unknown the projection of the final 3D box clipped to the image. A source's
    2D box is its own box's projection or an image measurement; refinement, which keeps the size
    and moves a box by at most ``max_center_shift_m``, does not make the projection fit better
    (scripts/measure_box2d.py)."""
    box7, refinement = refined
    box2d = draft.box2d
    if not np.isfinite(box2d).all():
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
