"""Fusion configuration: dataclasses with the paper's setup as defaults, loaded from TOML.

A config file has one table per step (``[lifting]``, ``[matching]``, ``[decisions]``,
``[pseudo3d]``, ``[refinement]``) plus the top-level ``class_priors`` path; every key is
optional and every threshold carries its unit in its name (``match_distance_m``). Unknown keys
and values of the wrong type raise :class:`~fusion_core.errors.ConfigError` naming the file and
the key. ``resources/configs/paper.toml`` spells out the paper's setup.
"""

from __future__ import annotations

import math
import tomllib
import types
import typing
from dataclasses import dataclass, field, fields, is_dataclass, replace
from pathlib import Path
from typing import Any

from fusion_core.errors import ConfigError

RESOURCES = Path(__file__).resolve().parents[1] / "resources"
DEFAULT_CLASS_PRIORS = RESOURCES / "class_priors.toml"
PAPER_CONFIG = RESOURCES / "configs" / "paper.toml"

SCORE_RULES = ("prob_or", "max", "mean", "product")
GROUND_MODELS = ("plane", "camera_height")


@dataclass(frozen=True, slots=True)
class LiftingConfig:
    """Lifting a 2D mask to its LiDAR points (points-in-view + lifting steps)."""

    #: pixels peeled off the mask border, so points bleeding onto the background stay out
    mask_erosion_px: int = 2
    #: "plane": a ground plane fitted per frame (RANSAC); "camera_height": flat ground at
    #: ``camera_height_m`` below the camera
    ground_model: str = "plane"
    #: height of the KITTI colour camera above the road, metres (the ground prior)
    camera_height_m: float = 1.65
    #: points lower than this above the ground are ground, metres
    ground_clearance_m: float = 0.25
    #: RANSAC inlier distance when fitting the ground plane, metres
    ground_inlier_m: float = 0.08
    #: a fitted plane tilted more than this from the camera's vertical, or more than
    #: ``ground_max_offset_m`` from the prior, is rejected for the prior
    ground_max_tilt_deg: float = 10.0
    ground_max_offset_m: float = 0.5
    #: DBSCAN neighbourhood radius and core size for the lifted points
    cluster_eps_m: float = 0.5
    cluster_min_samples: int = 3
    #: clusters with at least this fraction of the largest one's points tie; the nearest wins
    cluster_tie_ratio: float = 0.7
    #: fewer points than this in the dominant cluster: the object has no 3D support
    min_points: int = 5
    #: push the lifted centre back along the viewing ray by the half depth the visible
    #: surface misses (from the class size prior), so it compares with box centres
    center_correction: bool = True


@dataclass(frozen=True, slots=True)
class MatchingConfig:
    """Matching lifted camera objects to LiDAR boxes by 3D centre distance."""

    #: largest Euclidean distance between matched centres, metres
    match_distance_m: float = 2.5
    #: extra (camera class, LiDAR class) pairs that may match besides equal classes; the
    #: fused object takes the LiDAR class (a rider whose bicycle the camera did not see)
    compatible_classes: tuple[tuple[str, str], ...] = (("Pedestrian", "Cyclist"),)


@dataclass(frozen=True, slots=True)
class DecisionConfig:
    """Scores of matched pairs, rescue of LiDAR-only and override of camera-only objects."""

    #: how a matched pair's scores combine: prob_or 1-(1-a)(1-b), max, mean, product
    score_rule: str = "prob_or"
    #: (raw score, probability) knots, raw scores increasing: LiDAR scores are mapped through
    #: them (linear in between, clamped outside) before combination and rescue, for detectors
    #: whose scores are not probabilities (scripts/calibrate_lidar_scores.py); empty: as given
    lidar_score_calibration: tuple[tuple[float, float], ...] = ()
    rescue: bool = True
    #: an unmatched LiDAR box the camera could see is kept when its score is at least this
    #: (the camera's silence already counts against it)
    rescue_min_score: float = 0.5
    #: an unmatched LiDAR box the camera could not see (hidden, or too small) is kept from this
    #: score: the camera's silence says nothing about it, and keeping a detection right with
    #: probability p raises F1 when p > F1 / 2 (Lipton et al., 2014), ~0.35 at F1 ~0.7
    rescue_occluded_min_score: float = 0.35
    #: a LiDAR box is hidden from the camera when at least this fraction of its projected 2D box
    #: lies outside the image or behind nearer objects (more hidden than seen)
    hidden_min_fraction: float = 0.5
    #: a LiDAR box projecting lower than this is too small for the camera detector to resolve,
    #: pixels: one cell of YOLOv8's finest stride (8 px at its 640 px input, which sees KITTI's
    #: 1242 px images at 0.52 x: 15.5 px)
    camera_min_height_px: float = 16.0
    override: bool = True
    #: an unmatched camera object becomes a 3D box when its score is at least this
    override_min_score: float = 0.6
    #: an override's lifted cluster is grown among the whole scan's points (outside the image
    #: too) before the box is fitted (:mod:`~fusion_core.fusion.growth`)
    override_grow: bool = True
    #: a camera object cut by the image border whose (grown) cluster's longer BEV side is below
    #: this fraction of its class's width is too poorly observed for a box and is skipped:
    #: any view of a whole object shows at least its width
    override_cut_min_side_fraction: float = 0.5
    #: an override box overlapping a fused object by more than this BEV IoU is that object
    #: seen again (two things cannot stand in one place) and is dropped
    override_max_overlap_iou: float = 0.1
    #: classes fusion outputs; camera detections of other classes are dropped
    classes: tuple[str, ...] = ("Car", "Pedestrian", "Cyclist")


@dataclass(frozen=True, slots=True)
class Pseudo3DConfig:
    """Camera-only boxes from the class priors and the projection."""

    #: rotation_y given to a camera-only box (its heading is not observed): -pi/2, a box
    #: driving away along the camera axis, KITTI's most frequent heading
    rotation_y_rad: float = -math.pi / 2
    #: uncertainty of a mask's bottom edge / 2D box height, pixels
    edge_sigma_px: float = 2.0
    #: a box edge within this of the image border is cut by it and not used, pixels
    border_margin_px: float = 3.0


@dataclass(frozen=True, slots=True)
class RefinementConfig:
    """Re-fitting every fused box to its own points."""

    enabled: bool = True
    #: the box is enlarged by this on every side to gather its points, metres
    box_margin_m: float = 0.3
    cluster_eps_m: float = 0.5
    cluster_min_samples: int = 3
    #: fewer points than this (gathered, or kept by DBSCAN): refinement is skipped
    min_points: int = 10
    #: the PCA yaw is used only when the footprint's principal spread (standard deviation)
    #: is this many times the minor one: a car seen side and rear (an L) tilts the principal
    #: axis towards the diagonal, 12° at elongation 3.7 (whole rear), 4° at 8
    min_elongation: float = 8.0
    #: PCA yaws further than this from the box's own heading are not trusted, degrees
    max_yaw_change_deg: float = 25.0
    #: a re-fit moving the centre further than this is not trusted, metres
    max_center_shift_m: float = 1.0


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

    def __post_init__(self):
        _check_choice("decisions.score_rule", self.decisions.score_rule, SCORE_RULES)
        _check_choice("lifting.ground_model", self.lifting.ground_model, GROUND_MODELS)
        knots = self.decisions.lidar_score_calibration
        raw = [k[0] for k in knots]
        increasing = all(b > a for a, b in zip(raw, raw[1:], strict=False))
        if not increasing or any(not 0 <= k[1] <= 1 for k in knots):
            raise ConfigError(
                "decisions.lidar_score_calibration: expected [raw, probability] "
                "pairs with raw scores increasing and probabilities in [0, 1]"
            )


def load_config(path: str | Path) -> FusionConfig:
    """The :class:`FusionConfig` of a TOML file; missing keys keep their defaults."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such config file") from None
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise ConfigError(f"{path}: not a readable TOML file ({exc})") from None
    if isinstance(data.get("class_priors"), str):
        data["class_priors"] = str((path.parent / data["class_priors"]).resolve())
    try:
        return _build(FusionConfig, data, "")
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None


def config_to_dict(config: FusionConfig) -> dict[str, Any]:
    """The config as TOML-/JSON-safe nested dicts (tuples become lists, paths strings)."""

    def plain(value):
        if is_dataclass(value):
            return {f.name: plain(getattr(value, f.name)) for f in fields(value)}
        if isinstance(value, tuple):
            return [plain(v) for v in value]
        return str(value) if isinstance(value, Path) else value

    return plain(config)


def config_from_dict(data: dict[str, Any]) -> FusionConfig:
    """The inverse of :func:`config_to_dict` (e.g. a run's ``run.json``)."""
    return _build(FusionConfig, data, "")


def with_overrides(config: FusionConfig, **sections: dict[str, Any]) -> FusionConfig:
    """A copy with some keys replaced, e.g. ``with_overrides(c, decisions={"rescue": False})``."""
    data = config_to_dict(config)
    for section, values in sections.items():
        data[section].update(values)
    return config_from_dict(data)


def _build(cls, data: Any, where: str):
    if not isinstance(data, dict):
        raise ConfigError(
            f"{where.rstrip('.') or 'config'}: expected a table, got {_type_name(data)}"
        )
    hints = typing.get_type_hints(cls)
    known = {f.name: f for f in fields(cls)}
    unknown = sorted(set(data) - set(known))
    if unknown:
        raise ConfigError(
            f"unknown key '{where}{unknown[0]}'; expected one of {', '.join(sorted(known))}"
        )
    values = {}
    for name, value in data.items():
        key = f"{where}{name}"
        kind = hints[name]
        if is_dataclass(kind):
            values[name] = _build(kind, value, f"{key}.")
        else:
            values[name] = _convert(value, kind, key)
    return replace(cls(), **values) if values else cls()


def _convert(value: Any, kind, key: str):
    """``value`` as ``kind`` (bool, int, float, str, Path, tuple[...]) or a ConfigError."""
    origin = typing.get_origin(kind)
    if origin is tuple:
        args = typing.get_args(kind)
        if not isinstance(value, list | tuple):
            raise ConfigError(f"{key}: expected an array, got {_type_name(value)}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(v, args[0], f"{key}[{i}]") for i, v in enumerate(value))
        if len(value) != len(args):
            raise ConfigError(f"{key}: expected {len(args)} values, got {len(value)}")
        pairs = enumerate(zip(value, args, strict=True))
        return tuple(_convert(v, a, f"{key}[{i}]") for i, (v, a) in pairs)
    if isinstance(kind, types.UnionType):
        raise TypeError(f"unsupported config type {kind}")
    if kind is bool:
        ok = isinstance(value, bool)
    elif kind is int:
        ok = isinstance(value, int) and not isinstance(value, bool)
    elif kind is float:
        ok = isinstance(value, int | float) and not isinstance(value, bool)
    elif kind in (str, Path):
        ok = isinstance(value, str)
    else:
        raise TypeError(f"unsupported config type {kind}")
    if not ok:
        raise ConfigError(f"{key}: expected {_type_name(kind)}, got {value!r}")
    return kind(value)


def _check_choice(key: str, value: str, choices: tuple[str, ...]) -> None:
    if value not in choices:
        raise ConfigError(f"{key}: expected one of {', '.join(choices)}, got {value!r}")


def _type_name(value_or_type) -> str:
    names = {
        bool: "a boolean",
        int: "an integer",
        float: "a number",
        str: "a string",
        Path: "a path string",
        dict: "a table",
        list: "an array",
    }
    kind = value_or_type if isinstance(value_or_type, type) else type(value_or_type)
    return names.get(kind, kind.__name__)
