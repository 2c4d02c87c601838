"""Which labels a bulk accept or reject takes."""

from __future__ import annotations

from dataclasses import dataclass

from fusion_core.annotation.labels import Label, ReviewState
from fusion_core.errors import OperationError
from fusion_core.model import Rule


@dataclass(frozen=True, slots=True)
class LabelFilter:
    """Which labels a bulk accept or reject takes: all conditions given must hold (an empty
    filter takes every label). ``rules``: provenance rules (a hand-made label has none, so it
    matches no rule); ``states``: review states; score and match distance (metres) ranges are
    inclusive, and a label without a match distance fails a distance condition; ``label_ids``:
    only these labels (a reviewer's multi-selection)."""

    classes: tuple[str, ...] = ()
    rules: tuple[str, ...] = ()
    states: tuple[str, ...] = ()
    min_score: float | None = None
    max_score: float | None = None
    min_match_distance_m: float | None = None
    max_match_distance_m: float | None = None
    label_ids: tuple[int, ...] = ()

    def __post_init__(self):
        for key, allowed in (("rules", Rule), ("states", ReviewState)):
            values = {str(v) for v in allowed}
            wrong = [v for v in getattr(self, key) if v not in values]
            if wrong:
                raise OperationError(
                    f"where.{key}: {wrong[0]!r} is not one of {', '.join(sorted(values))}"
                )

    def __call__(self, label: Label) -> bool:
        provenance = label.provenance
        score = float(label.box.score[0])
        distance = None if provenance is None else provenance.match_distance_m
        return (
            (not self.label_ids or label.label_id in self.label_ids)
            and (not self.classes or label.class_name in self.classes)
            and (not self.rules or (provenance is not None and provenance.rule in self.rules))
            and (not self.states or label.state in self.states)
            and _within(score, self.min_score, self.max_score)
            and (
                (self.min_match_distance_m is None and self.max_match_distance_m is None)
                or (
                    distance is not None
                    and _within(distance, self.min_match_distance_m, self.max_match_distance_m)
                )
            )
        )

    def describe(self) -> str:
        parts = [
            f"{key} {' or '.join(getattr(self, key))}"
            for key in ("classes", "rules", "states")
            if getattr(self, key)
        ]
        if self.label_ids:
            parts.append(f"labels {', '.join(map(str, self.label_ids))}")
        for what, low, high in (
            ("score", self.min_score, self.max_score),
            ("match distance", self.min_match_distance_m, self.max_match_distance_m),
        ):
            parts += [
                f"{what} {sign} {v:g}" for sign, v in ((">=", low), ("<=", high)) if v is not None
            ]
        return ", ".join(parts) or "all"


def _within(value: float, low: float | None, high: float | None) -> bool:
    return (low is None or value >= low) and (high is None or value <= high)
