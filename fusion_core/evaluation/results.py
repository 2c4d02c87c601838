"""What an evaluation returns, as values, and their JSON (docs/formats.md, "Evaluation JSON").

An :class:`Evaluation` holds the KITTI AP of each class (:class:`ClassAP`: an
:class:`AveragePrecision` per metric, on the 11- and 40-point recall grids, at each difficulty)
and the paper's metrics (:class:`PaperMetrics`: :class:`Counts` per matching criterion and
class). Each value's ``to_json()`` is its part of the documented JSON object, keys in the order
they are written.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from fusion_core.io_utils import atomic_write_text

AP_METRICS = ("2d", "bev", "3d", "aos")


@dataclass(frozen=True, slots=True)
class ByDifficulty:
    """One figure at KITTI's easy, moderate and hard levels; iterates in that order."""

    easy: float
    moderate: float
    hard: float

    def __iter__(self) -> Iterator[float]:
        return iter((self.easy, self.moderate, self.hard))


@dataclass(frozen=True, slots=True)
class AveragePrecision:
    """One class's AP under one metric, percent: the interpolated precision averaged over 11
    recall points (0, 0.1, .., 1; ``r11``) and over 40 (1/40, 2/40, .., 1; ``r40``)."""

    r11: ByDifficulty
    r40: ByDifficulty

    def on_grid(self, grid: str) -> ByDifficulty:
        """The AP on the recall grid ``grid``, "R11" or "R40"."""
        if grid == "R11":
            return self.r11
        if grid == "R40":
            return self.r40
        raise ValueError(f"recall grid {grid!r}: expected R11 or R40")

    def to_json(self) -> dict[str, list[float]]:
        return {"R11": list(self.r11), "R40": list(self.r40)}


@dataclass(frozen=True, slots=True)
class ClassAP:
    """One class's KITTI AP on image boxes (``ap_2d``), bird's-eye boxes (``ap_bev``) and 3D
    boxes (``ap_3d``), and its average orientation similarity (``aos``; None when the detections
    carry no observation angle)."""

    class_name: str
    ap_2d: AveragePrecision
    ap_bev: AveragePrecision
    ap_3d: AveragePrecision
    aos: AveragePrecision | None

    def by_metric(self) -> tuple[tuple[str, AveragePrecision | None], ...]:
        """(metric, AP) for each of :data:`AP_METRICS`, in that order."""
        return tuple(zip(AP_METRICS, (self.ap_2d, self.ap_bev, self.ap_3d, self.aos), strict=True))

    def to_json(self) -> dict[str, dict[str, list[float]] | None]:
        return {metric: None if ap is None else ap.to_json() for metric, ap in self.by_metric()}


@dataclass(frozen=True, slots=True)
class KittiAP:
    """The KITTI AP of each evaluated class, in the order evaluated."""

    classes: tuple[ClassAP, ...]

    def of(self, class_name: str) -> ClassAP:
        """The AP of ``class_name``; KeyError if it was not evaluated."""
        for per_class in self.classes:
            if per_class.class_name == class_name:
                return per_class
        raise KeyError(f"no KITTI AP of class {class_name!r}")

    def to_json(self) -> dict[str, dict]:
        return {per_class.class_name: per_class.to_json() for per_class in self.classes}


@dataclass(frozen=True, slots=True)
class Counts:
    """One class's true positives, false positives and false negatives under one matching
    criterion, and the summed 3D IoU of the true-positive pairs; the paper's metrics follow from
    them, each 0 where it is undefined."""

    tp: int = 0
    fp: int = 0
    fn: int = 0
    iou_sum: float = 0.0

    def __add__(self, other: Counts) -> Counts:
        return Counts(
            self.tp + other.tp, self.fp + other.fp, self.fn + other.fn, self.iou_sum + other.iou_sum
        )

    @property
    def precision(self) -> float:
        return self.tp / (self.tp + self.fp) if self.tp + self.fp else 0.0

    @property
    def recall(self) -> float:
        return self.tp / (self.tp + self.fn) if self.tp + self.fn else 0.0

    @property
    def f1(self) -> float:
        precision, recall = self.precision, self.recall
        return 2 * precision * recall / (precision + recall) if precision + recall else 0.0

    @property
    def miou(self) -> float:
        """The mean 3D IoU of the true-positive pairs."""
        return self.iou_sum / self.tp if self.tp else 0.0

    def to_json(self) -> dict[str, float | int]:
        return {
            "precision": self.precision,
            "recall": self.recall,
            "f1": self.f1,
            "miou": self.miou,
            "tp": self.tp,
            "fp": self.fp,
            "fn": self.fn,
        }


@dataclass(frozen=True, slots=True)
class PaperMetrics:
    """The paper's metrics: ``counts[i][j]`` under matching criterion ``criteria[i]`` for class
    ``classes[j]``. Detections scoring below ``min_score`` took no part."""

    criteria: tuple[str, ...]
    classes: tuple[str, ...]
    counts: tuple[tuple[Counts, ...], ...]
    min_score: float

    def of(self, criterion: str, class_name: str) -> Counts:
        """The counts of ``class_name`` under ``criterion``; KeyError if either was not
        evaluated."""
        row = _position(criterion, self.criteria, "criterion")
        return self.counts[row][_position(class_name, self.classes, "class")]

    def per_class(self, criterion: str) -> tuple[tuple[str, Counts], ...]:
        """(class, counts) under ``criterion``, in the order evaluated."""
        row = _position(criterion, self.criteria, "criterion")
        return tuple(zip(self.classes, self.counts[row], strict=True))

    def to_json(self) -> dict[str, dict[str, dict[str, float | int]]]:
        return {
            criterion: {
                class_name: counts.to_json() for class_name, counts in self.per_class(criterion)
            }
            for criterion in self.criteria
        }


@dataclass(frozen=True, slots=True)
class Evaluation:
    """One detector's results on a set of frames against their labels: the KITTI AP and the
    paper's metrics."""

    kitti_ap: KittiAP
    paper_metrics: PaperMetrics

    def to_json(self) -> dict:
        return {
            "kitti_ap": self.kitti_ap.to_json(),
            "paper_metrics": self.paper_metrics.to_json(),
            "paper_metrics_min_score": self.paper_metrics.min_score,
        }


@dataclass(frozen=True, slots=True)
class Comparison:
    """A baseline's and the fusion's evaluations on the same frames; that of the fusion's ranked
    output (every candidate scored by its fused probability: what the KITTI AP of the fusion is
    read from) where the run has one, and that of the reviewed labels where there are reviews
    (each JSON key only then)."""

    baseline: Evaluation
    fused: Evaluation
    reviewed: Evaluation | None = None
    ranked: Evaluation | None = None

    def ap_methods(self) -> dict[str, Evaluation]:
        """The evaluations whose KITTI AP a table shows: the baseline and the fusion's ranked
        output (the decisions where there is none), and the reviewed labels where there are."""
        methods = {"Baseline": self.baseline}
        if self.ranked is None:
            methods["Fusion"] = self.fused
        else:
            methods["Fusion (ranked)"] = self.ranked
        if self.reviewed is not None:
            methods["Reviewed"] = self.reviewed
        return methods

    def to_json(self) -> dict[str, dict]:
        methods = {
            "baseline": self.baseline,
            "fused": self.fused,
            "ranked": self.ranked,
            "reviewed": self.reviewed,
        }
        return {name: e.to_json() for name, e in methods.items() if e is not None}


def write_json(path: str | Path, result: Evaluation | Comparison) -> Path:
    """Write ``result.to_json()`` as indented JSON, atomically."""
    return atomic_write_text(path, json.dumps(result.to_json(), indent=2) + "\n")


def _position(name: str, names: tuple[str, ...], what: str) -> int:
    """Where ``name`` is in ``names``; KeyError naming ``what`` and the names if nowhere."""
    if name not in names:
        raise KeyError(f"no paper metrics for {what} {name!r}: evaluated {', '.join(names)}")
    return names.index(name)
