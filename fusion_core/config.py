"""Fusion configuration: dataclasses with the paper's setup as defaults, loaded from TOML.

A config file has one table per step (``[lifting]``, ``[matching]``, ``[decisions]``,
``[pseudo3d]``, ``[refinement]``) plus the top-level paths ``class_priors``, ``camera_rates``
and ``lidar_rates``; every key is
optional and every threshold carries its unit in its name (``match_distance_m``). Each field
declares its range beside its default (:func:`~fusion_core.settings.setting`); unknown keys,
values of the wrong type and values out of range raise :class:`~fusion_core.errors.ConfigError`
naming the file and the key (:mod:`fusion_core.settings`). ``resources/configs/paper.toml``
spells out the paper's setup.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, fields, is_dataclass
from pathlib import Path
from typing import Any

from fusion_core.errors import ConfigError
from fusion_core.settings import (
    COUNT,
    NON_NEGATIVE,
    POSITIVE,
    UNIT_INTERVAL,
    Check,
    Range,
    from_dict,
    read_toml,
    setting,
    to_dict,
)

RESOURCES = Path(__file__).resolve().parents[1] / "resources"
DEFAULT_CLASS_PRIORS = RESOURCES / "class_priors.toml"
#: the rates at which YOLOv8n-seg-640, the project's camera stream, confirms LiDAR boxes
DEFAULT_CAMERA_RATES = RESOURCES / "rates" / "camera_yolov8n-seg-640.toml"
PAPER_CONFIG = RESOURCES / "configs" / "paper.toml"

SCORE_RULES = ("prob_or", "max", "mean", "product")
GROUND_MODELS = ("plane", "camera_height")
#: Mask erosion beyond half of KITTI's image height (375 px) empties every mask, which is then
#: used uneroded: larger values mean nothing, and the (2k + 1)² kernel grows without bound.
MAX_MASK_EROSION_PX = 200


def _increasing_probability_knots(knots: tuple[tuple[float, float], ...]) -> bool:
    raw = [k[0] for k in knots]
    increasing = all(b > a for a, b in zip(raw, raw[1:], strict=False))
    return increasing and all(0 <= k[1] <= 1 for k in knots)


#: the key of the LiDAR score calibration, in a config's [decisions] and in its own file
SCORE_CALIBRATION_KEY = "lidar_score_calibration"
SCORE_KNOTS = Check(
    _increasing_probability_knots,
    "[raw, probability] pairs with raw scores increasing and probabilities in [0, 1]",
)


@dataclass(frozen=True, slots=True)
class LiftingConfig:
    """Lifting a 2D mask to its LiDAR points (points-in-view + lifting steps)."""

    #: pixels peeled off the mask border, so points bleeding onto the background stay out
    mask_erosion_px: int = setting(2, Range(0, MAX_MASK_EROSION_PX))
    #: "plane": a ground plane fitted per frame (RANSAC); "camera_height": flat ground at
    #: ``camera_height_m`` below the camera
    ground_model: str = setting("plane", choices=GROUND_MODELS)
    #: height of the KITTI colour camera above the road, metres (the ground prior)
    camera_height_m: float = setting(1.65, POSITIVE)
    #: points lower than this above the ground are ground, metres
    ground_clearance_m: float = setting(0.25, NON_NEGATIVE)
    #: RANSAC inlier distance when fitting the ground plane, metres
    ground_inlier_m: float = setting(0.08, POSITIVE)
    #: a fitted plane tilted more than this from the camera's vertical, or more than
    #: ``ground_max_offset_m`` from the prior, is rejected for the prior
    ground_max_tilt_deg: float = setting(10.0, Range(0, 90))
    ground_max_offset_m: float = setting(0.5, POSITIVE)
    #: DBSCAN neighbourhood radius and core size for the lifted points
    cluster_eps_m: float = setting(0.5, POSITIVE)
    cluster_min_samples: int = setting(3, COUNT)
    #: clusters with at least this fraction of the largest one's points tie; the nearest wins
    cluster_tie_ratio: float = setting(0.7, Range(0, 1, low_open=True))
    #: fewer points than this in the dominant cluster: the object has no 3D support
    min_points: int = setting(5, COUNT)
    #: push the lifted centre back along the viewing ray by the half depth the visible
    #: surface misses (from the class size prior), so it compares with box centres
    center_correction: bool = True


@dataclass(frozen=True, slots=True)
class MatchingConfig:
    """Matching lifted camera objects to LiDAR boxes by 3D centre distance."""

    #: largest Euclidean distance between matched centres, metres
    match_distance_m: float = setting(2.5, POSITIVE)
    #: extra (camera class, LiDAR class) pairs that may match besides equal classes; the
    #: fused object takes the LiDAR class (a rider whose bicycle the camera did not see)
    compatible_classes: tuple[tuple[str, str], ...] = (("Pedestrian", "Cyclist"),)


@dataclass(frozen=True, slots=True)
class DecisionConfig:
    """Scores of matched pairs, rescue of LiDAR-only and override of camera-only objects."""

    #: how a matched pair's scores combine: prob_or 1-(1-a)(1-b), max, mean, product
    score_rule: str = setting("prob_or", choices=SCORE_RULES)
    #: (raw score, probability) knots, raw scores increasing: LiDAR scores are mapped through
    #: them (linear in between, clamped outside) before combination and rescue, for detectors
    #: whose scores are not probabilities (scripts/calibrate_lidar_scores.py); empty: as given.
    #: In a config file it may instead name a TOML file holding this key (relative to the
    #: config), as the script writes it (resources/calibration/)
    lidar_score_calibration: tuple[tuple[float, float], ...] = setting((), check=SCORE_KNOTS)
    rescue: bool = True
    #: an unmatched LiDAR box the camera could see is kept when its score is at least this
    #: (the camera's silence already counts against it)
    rescue_min_score: float = setting(0.5, UNIT_INTERVAL)
    #: an unmatched LiDAR box the camera could not see (hidden, or too small) is kept from this
    #: score: the camera's silence says nothing about it, and keeping a detection right with
    #: probability p raises F1 when p > F1 / 2 (Lipton et al., 2014), ~0.35 at F1 ~0.7
    rescue_occluded_min_score: float = setting(0.35, UNIT_INTERVAL)
    #: a LiDAR box is hidden from the camera when at least this fraction of its projected 2D box
    #: lies outside the image or behind nearer objects (more hidden than seen)
    hidden_min_fraction: float = setting(0.5, UNIT_INTERVAL)
    #: a LiDAR box projecting lower than this is too small for the camera detector to resolve,
    #: pixels: one cell of YOLOv8's finest stride (8 px at its 640 px input, which sees KITTI's
    #: 1242 px images at 0.52 x: 15.5 px)
    camera_min_height_px: float = setting(16.0, NON_NEGATIVE)
    #: matched pairs of these classes (the camera seeing the same class) take the camera's 2D
    #: box; every other object with a LiDAR box takes that box's: its source's, or where the
    #: source gives none its projection clipped to the image. Measured on the train
    #: frames (scripts/measure_box2d.py, docs/results.md): a car's projection fits its label
    #: better than its mask box, a pedestrian's mask box (limbs, not a cuboid) as well or better
    camera_box2d_classes: tuple[str, ...] = ("Pedestrian",)
    override: bool = True
    #: an unmatched camera object becomes a 3D box when its score is at least this
    override_min_score: float = setting(0.6, UNIT_INTERVAL)
    #: an override's lifted cluster is grown among the whole scan's points (outside the image
    #: too) before the box is fitted (:mod:`~fusion_core.fusion.growth`)
    override_grow: bool = True
    #: a camera object cut by the image border whose (grown) cluster's longer BEV side is below
    #: this fraction of its class's width is too poorly observed for a box and is skipped:
    #: any view of a whole object shows at least its width
    override_cut_min_side_fraction: float = setting(0.5, NON_NEGATIVE)
    #: an override box overlapping a fused object by more than this BEV IoU is that object
    #: seen again (two things cannot stand in one place) and is dropped
    override_max_overlap_iou: float = setting(0.1, UNIT_INTERVAL)
    #: classes fusion outputs; camera detections of other classes are dropped
    classes: tuple[str, ...] = setting(("Car", "Pedestrian", "Cyclist"), non_empty=True)


@dataclass(frozen=True, slots=True)
class Pseudo3DConfig:
    """Camera-only boxes from the class priors and the projection."""

    #: rotation_y given to a camera-only box (its heading is not observed): -pi/2, a box
    #: driving away along the camera axis, KITTI's most frequent heading
    rotation_y_rad: float = setting(-math.pi / 2, Range(-math.pi, math.pi))
    #: uncertainty of a mask's bottom edge / 2D box height, pixels
    edge_sigma_px: float = setting(2.0, POSITIVE)
    #: a box edge within this of the image border is cut by it and not used, pixels
    border_margin_px: float = setting(3.0, NON_NEGATIVE)


@dataclass(frozen=True, slots=True)
class RefinementConfig:
    """Re-fitting every fused box to its own points."""

    enabled: bool = True
    #: the box is enlarged by this on every side to gather its points, metres
    box_margin_m: float = setting(0.3, NON_NEGATIVE)
    cluster_eps_m: float = setting(0.5, POSITIVE)
    cluster_min_samples: int = setting(3, COUNT)
    #: fewer points than this (gathered, or kept by DBSCAN): refinement is skipped
    min_points: int = setting(10, COUNT)
    #: the PCA yaw is used only when the footprint's principal spread (standard deviation)
    #: is this many times the minor one: a car seen side and rear (an L) tilts the principal
    #: axis towards the diagonal, 12° at elongation 3.7 (whole rear), 4° at 8
    min_elongation: float = setting(8.0, Range(1))
    #: PCA yaws further than this from the box's own heading are not trusted, degrees
    max_yaw_change_deg: float = setting(25.0, Range(0, 180))
    #: a re-fit moving the centre further than this is not trusted, metres
    max_center_shift_m: float = setting(1.0, NON_NEGATIVE)
    #: fit the size too (:mod:`fusion_core.fusion.fit`, what ``fit_to_points`` does): the
    #: visible sides and the class's size distribution, for detectors whose boxes take the
    #: class's median size; the trust limits above then do not apply
    fit_size: bool = False


@dataclass(frozen=True, slots=True)
class FusionConfig:
    """The whole fusion setup; the defaults are the paper's (see paper.toml)."""

    lifting: LiftingConfig = field(default_factory=LiftingConfig)
    matching: MatchingConfig = field(default_factory=MatchingConfig)
    decisions: DecisionConfig = field(default_factory=DecisionConfig)
    pseudo3d: Pseudo3DConfig = field(default_factory=Pseudo3DConfig)
    refinement: RefinementConfig = field(default_factory=RefinementConfig)
    #: TOML of per-class size priors (scripts/make_class_priors.py); relative paths are
    #: relative to the config file
    class_priors: Path = DEFAULT_CLASS_PRIORS
    #: confirmation rates files (:mod:`~fusion_core.fusion.probability`): how often the camera
    #: stream matches right and wrong LiDAR boxes, and the LiDAR stream right and wrong camera
    #: objects (scripts/estimate_confirmation_rates.py); "": none, the other stream's silence
    #: is not counted; relative paths are relative to the config file
    camera_rates: str = str(DEFAULT_CAMERA_RATES)
    lidar_rates: str = ""


def load_config(path: str | Path) -> FusionConfig:
    """The :class:`FusionConfig` of a TOML file; missing keys keep their defaults."""
    path = Path(path)
    data = read_toml(path, "config file")
    for key in ("class_priors", "camera_rates", "lidar_rates"):
        if isinstance(data.get(key), str) and data[key]:
            data[key] = str((path.parent / data[key]).resolve())
    decisions = data.get("decisions")
    if isinstance(decisions, dict) and isinstance(decisions.get(SCORE_CALIBRATION_KEY), str):
        decisions[SCORE_CALIBRATION_KEY] = read_score_calibration(
            path.parent / decisions[SCORE_CALIBRATION_KEY]
        )
    return from_dict(FusionConfig, data, source=path)


def read_score_calibration(path: str | Path) -> list:
    """The ``lidar_score_calibration`` knots of a score calibration file (TOML, the key at its
    top level); checked, as a config's, where the config is read."""
    path = Path(path)
    data = read_toml(path, "score calibration file")
    if SCORE_CALIBRATION_KEY not in data:
        raise ConfigError(f"{path}: no {SCORE_CALIBRATION_KEY} key")
    return data[SCORE_CALIBRATION_KEY]


def config_to_dict(config: FusionConfig) -> dict[str, Any]:
    """The config as TOML-/JSON-safe nested dicts (tuples become lists, paths strings)."""
    return to_dict(config)


def config_from_dict(data: dict[str, Any]) -> FusionConfig:
    """The inverse of :func:`config_to_dict` (e.g. a run's ``run.json``), every value checked."""
    return from_dict(FusionConfig, data)


def with_overrides(config: FusionConfig, **sections: dict[str, Any]) -> FusionConfig:
    """A copy with some keys replaced, e.g. ``with_overrides(c, decisions={"rescue": False})``;
    the new values are checked as a file's are."""
    data = config_to_dict(config)
    for section, values in sections.items():
        data[section].update(values)
    return config_from_dict(data)


def with_settings(config: FusionConfig, settings: list[str]) -> FusionConfig:
    """``config`` with ``SECTION.KEY=VALUE`` settings applied (VALUE in TOML syntax)."""
    sections_of = {f.name for f in fields(config) if is_dataclass(getattr(config, f.name))}
    sections: dict[str, dict] = {}
    for assignment in settings:
        key, equals, value = assignment.partition("=")
        section, _, name = key.strip().partition(".")
        if not (equals and name and value.strip() and section in sections_of):
            raise ConfigError(
                f"setting {assignment!r}: expected SECTION.KEY=VALUE with SECTION one of "
                f"{', '.join(sorted(sections_of))}, e.g. matching.match_distance_m=1.5"
            )
        try:
            parsed = tomllib.loads(f"value = {value.strip()}")["value"]
        except tomllib.TOMLDecodeError:
            raise ConfigError(f"setting {assignment!r}: VALUE must be a TOML value") from None
        sections.setdefault(section, {})[name] = parsed
    try:
        return with_overrides(config, **sections)
    except ConfigError as exc:
        raise ConfigError(f"settings: {exc}") from None
