"""A frame's decision inputs, recorded once, and its decisions made again from them.

:func:`capture` takes from a :class:`~fusion_core.fusion.engine.FrameFusion` everything the
decisions read that the thresholds of :data:`REDECIDABLE_KEYS` cannot change: each camera
detection's 2D box and score, each fused camera object's lift (centre or why none), the box an
override would give it (made ``forced``, its unmatched reason left as
:data:`~fusion_core.fusion.decisions.UNMATCHED`), and every possible draft box (each fused LiDAR
box, each override box) refined. A :class:`RecordedFusion` answers
:func:`~fusion_core.fusion.engine.decide`'s questions from them under another config, with the
engine's own rules: matching, combination, the occluders and visibility (from the camera masks,
at the distances the new matches give), rescue, the override refusal, the overlap check and the
finish are computed as a run computes them.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np

from fusion_core.config import FusionConfig, config_to_dict
from fusion_core.errors import ConfigError
from fusion_core.fusion.decisions import Draft
from fusion_core.fusion.engine import FrameFusion, _fused_rows, calibrated
from fusion_core.fusion.matching import Match
from fusion_core.fusion.visibility import Occluder, Visibility
from fusion_core.model import Boxes3D, Candidate, Detections2D, Frame, Refinement

#: the config keys (SECTION.KEY) a recorded frame can be decided again under: every other key
#: changes what :func:`capture` records (the lift, the override boxes, the refinement)
REDECIDABLE_KEYS = (
    "matching.match_distance_m",
    "decisions.score_rule",
    "decisions.rescue",
    "decisions.rescue_min_score",
    "decisions.rescue_occluded_min_score",
    "decisions.hidden_min_fraction",
    "decisions.camera_min_height_px",
    "decisions.override",
    "decisions.override_min_score",
    "decisions.override_max_overlap_iou",
)
#: what else a record can be decided again under: the LiDAR score calibration (the scores the
#: thresholds read) and the confirmation rates (the fused probabilities of the ranking), which
#: ``adapt`` re-estimates from reviewed frames
ESTIMATED_KEYS = ("decisions.lidar_score_calibration", "camera_rates", "lidar_rates")


@dataclass(frozen=True, slots=True)
class LiftSummary:
    """What the decisions read of a camera object's :class:`~fusion_core.fusion.lifting.
    LiftedObject`: ``center`` (3,) rect or None without 3D support (``reason`` says why),
    ``point_count`` cluster points, ``mask_points`` points in the mask above the ground,
    ``depth_range_m`` (nearest, farthest) rect z of the cluster, ``correction_m`` how far the
    centre was pushed back along the viewing ray."""

    center: np.ndarray | None
    point_count: int
    mask_points: int
    depth_range_m: tuple[float, float] | None
    correction_m: float
    reason: str

    @property
    def supported(self) -> bool:
        return self.center is not None

    @classmethod
    def of(cls, lifted) -> LiftSummary:
        return cls(
            lifted.center,
            lifted.point_count,
            lifted.mask_points,
            lifted.depth_range_m,
            lifted.correction_m,
            lifted.reason,
        )


@dataclass(frozen=True, slots=True)
class RefinedBox:
    """A draft box (7,) rect, the box refinement made of it (7,) rect, and how."""

    box7: np.ndarray
    refined7: np.ndarray
    refinement: Refinement


@dataclass(frozen=True, slots=True)
class DecisionInputs:
    """One frame's recorded decision inputs.

    ``camera_xyxy`` (N, 4) image boxes and ``camera_score`` (N,) of every camera detection, as
    fusion saw them (the masks are the run's camera file's); ``camera_class`` (N,) their
    classes; ``lifted`` and ``overrides`` by camera row of a fused class: the lift, and the
    forced override (a :class:`Draft`, or the :class:`Candidate` of an object too poorly
    observed for a box), whose texts hold :data:`~fusion_core.fusion.decisions.UNMATCHED`;
    ``refined``: every draft box a decision can make, refined.
    """

    camera_class: tuple[str, ...]
    camera_score: np.ndarray
    camera_xyxy: np.ndarray
    lifted: dict[int, LiftSummary]
    overrides: dict[int, Draft | Candidate]
    refined: tuple[RefinedBox, ...]

    def detections(self, masks: np.ndarray | None) -> Detections2D:
        """The camera detections with the (N, H, W) bool ``masks`` of the run's camera file."""
        return Detections2D(
            np.array(self.camera_class, dtype=str).reshape(-1),
            self.camera_score,
            self.camera_xyxy.reshape(-1, 4),
            masks,
        )


def capture(fusion: FrameFusion) -> DecisionInputs:
    """The decision inputs of a frame made ready for fusion (refinements already made by its
    decisions are reused)."""
    detections = fusion.detections
    overrides = {int(i): fusion.forced_override(int(i)) for i in fusion.camera_rows}
    boxes = [(fusion.boxes.array7[j], str(fusion.boxes.class_name[j])) for j in fusion.lidar_rows]
    boxes += [(d.box7, d.class_name) for d in overrides.values() if isinstance(d, Draft)]
    return DecisionInputs(
        tuple(str(c) for c in detections.class_name),
        np.asarray(detections.score, np.float64),
        np.asarray(detections.xyxy, np.float64).reshape(-1, 4),
        {i: LiftSummary.of(lifted) for i, lifted in fusion.lifted.items()},
        overrides,
        tuple(RefinedBox(b, *fusion.refined(b, c)) for b, c in boxes),
    )


def check_redecidable(recorded: FusionConfig, config: FusionConfig) -> None:
    """ConfigError unless ``config`` differs from the ``recorded`` run's only in
    :data:`REDECIDABLE_KEYS` and :data:`ESTIMATED_KEYS`; the message names the keys that differ
    and what can change."""
    old, new = _flat(config_to_dict(recorded)), _flat(config_to_dict(config))
    free = REDECIDABLE_KEYS + ESTIMATED_KEYS
    fixed = [key for key in new if new[key] != old.get(key) and key not in free]
    if fixed:
        raise ConfigError(
            f"{', '.join(fixed)}: cannot be decided again from a run's records (the lifting, "
            "the override boxes or the refinement would change: rerun `fusion-review run`); "
            f"what can: {', '.join(free)}"
        )


def _flat(config: dict) -> dict:
    """A config dict's values by ``SECTION.KEY`` (top-level keys by their name)."""
    flat = {}
    for name, value in config.items():
        if isinstance(value, dict):
            flat.update({f"{name}.{key}": v for key, v in value.items()})
        else:
            flat[name] = value
    return flat


class RecordedFusion(FrameFusion):
    """A frame's fusion answered from its :class:`DecisionInputs` under ``config``, which may
    differ from the recorded run's in :data:`REDECIDABLE_KEYS` and :data:`ESTIMATED_KEYS` only
    (:func:`check_redecidable`).

    ``frame`` gives the calibration and image size; ``masks`` (N, H, W) bool the camera masks;
    ``lidar`` the LiDAR boxes as the source gave them (rect). Matching, the matched drafts,
    the occluders, rescue and finish are the engine's; the occluders and the visibility of a
    box are computed once per set of matches; the override boxes and refinements are the
    recorded ones.
    """

    def __init__(
        self,
        frame: Frame,
        inputs: DecisionInputs,
        masks: np.ndarray | None,
        lidar: Boxes3D,
        config: FusionConfig,
    ):
        self.frame, self.config = frame, config
        self.detections = inputs.detections(masks)
        self._lidar = lidar
        self.boxes = calibrated(lidar, config)
        unfused: list[Candidate] = []
        detections = self.detections
        self.camera_rows = _fused_rows(
            "camera", detections.class_name, detections.score, config, unfused
        )
        self.lidar_rows = _fused_rows(
            "lidar", self.boxes.class_name, self.boxes.score, config, unfused
        )
        self.unfused = tuple(unfused)
        self.lifted = inputs.lifted
        self._overrides = inputs.overrides
        self._reasoned: dict[tuple[int, str], Draft | Candidate] = {}
        self._refined = {r.box7.tobytes(): (r.refined7, r.refinement) for r in inputs.refined}
        self._occluders: dict[tuple[Match, ...], list[Occluder]] = {}
        self._seen: dict[tuple[int, tuple[Match, ...]], Visibility] = {}

    def with_config(self, config: FusionConfig) -> RecordedFusion:
        """The same frame under another config (:func:`check_redecidable`), sharing the
        occluders and visibilities computed so far (the LiDAR scores calibrated again where
        its calibration differs)."""
        other = copy.copy(self)
        other.config = config
        knots = config.decisions.lidar_score_calibration
        if knots != self.config.decisions.lidar_score_calibration:
            other.boxes = calibrated(self._lidar, config)
        return other

    def occluders(self, matches: list[Match]) -> list[Occluder]:
        """The engine's occluders of ``matches``, made once per set of matches."""
        key = tuple(matches)
        if key not in self._occluders:
            self._occluders[key] = FrameFusion.occluders(self, matches)
        return self._occluders[key]

    def visibility(self, lidar: int, occluders: list[Occluder]) -> Visibility:
        """The engine's visibility, computed once per box and set of matches (``occluders``
        made by :meth:`occluders`; any other list is not remembered)."""
        matches = next((k for k, o in self._occluders.items() if o is occluders), None)
        if matches is None:
            return FrameFusion.visibility(self, lidar, occluders)
        if (lidar, matches) not in self._seen:
            self._seen[lidar, matches] = FrameFusion.visibility(self, lidar, occluders)
        return self._seen[lidar, matches]

    def forced_override(self, camera: int) -> Draft | Candidate:
        """The recorded forced override of camera row ``camera``."""
        return self._overrides[camera]

    def refined(self, box7: np.ndarray, class_name: str) -> tuple[np.ndarray, Refinement]:
        """The recorded refinement of a draft box (of any ``class_name``: one per box)."""
        key = np.asarray(box7, np.float64).tobytes()
        if key not in self._refined:
            raise ConfigError(
                f"frame {self.frame.frame_id}: a draft box the record holds no refinement of "
                "(the record was made by another version of the engine: rerun the frame)"
            )
        return self._refined[key]
