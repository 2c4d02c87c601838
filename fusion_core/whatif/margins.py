"""Decision margins: how far the quantity that decided each input was from its threshold.

A frame's *calls* are its fused objects and its dropped candidates of a fused class, each with
its :class:`Margin` s:

* a matched pair: the centre distance against ``match_distance_m``;
* an unmatched LiDAR box or lifted camera object: the distance to the nearest compatible
  centre of the other stream against ``match_distance_m`` (it would have matched below it);
* an unmatched LiDAR box (rescue enabled): its score against the rescue threshold that applied
  (:func:`~fusion_core.fusion.decisions.rescue_threshold`), and where the score lies between
  the two thresholds, so that the camera's view decided, its hidden fraction against
  ``hidden_min_fraction`` and its projected height against ``camera_min_height_px``;
* an unmatched camera object (override enabled): its score against ``override_min_score``.

A margin is in the threshold's unit (``value - threshold``, signed) and normalised (its size as a
fraction of the threshold), so that a pair matched at 2.4 m (0.04 of 2.5 m) is a closer call than
a box rescued at 0.6 against 0.5 (0.2). Distances and the view need the record's decision
inputs (format version 3); an older record gives the matched distances and the camera scores.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fusion_core.config import FusionConfig
from fusion_core.fusion.decisions import rescue_threshold
from fusion_core.fusion.matching import Match, center_distances
from fusion_core.fusion.recorded import RecordedFusion
from fusion_core.kitti import KittiDataset
from fusion_core.model import FusionResult, Rule
from fusion_core.runs import RunFolder
from fusion_core.whatif.redecide import RecordedRun


@dataclass(frozen=True, slots=True)
class Margin:
    """``value`` of ``quantity`` (in ``unit``) against the config's ``key`` = ``threshold``."""

    key: str
    quantity: str
    unit: str
    value: float
    threshold: float

    @property
    def margin(self) -> float:
        """``value - threshold`` in the threshold's unit: which side, and how far."""
        return self.value - self.threshold

    @property
    def normalised(self) -> float:
        """``|margin|`` as a fraction of the threshold (``|margin|`` itself at threshold 0)."""
        return abs(self.margin) / self.threshold if self.threshold > 0 else abs(self.margin)

    def describe(self) -> str:
        unit = f" {self.unit}" if self.unit else ""
        return (
            f"{self.quantity} {self.value:.3g}{unit} vs {self.key} {self.threshold:g}{unit} "
            f"(margin {self.margin:+.3g}{unit}, {self.normalised:.1%})"
        )

    def to_json(self) -> dict:
        return {
            "key": self.key,
            "quantity": self.quantity,
            "unit": self.unit,
            "value": self.value,
            "threshold": self.threshold,
            "margin": self.margin,
            "normalised": self.normalised,
        }


@dataclass(frozen=True, slots=True)
class Call:
    """One decision of frame ``frame_id``: a fused object (``object_id``) or a dropped
    candidate (``object_id`` None) of ``stream`` row ``index``, ``outcome`` its rule or
    "dropped", with its margins."""

    frame_id: str
    object_id: int | None
    stream: str
    index: int
    class_name: str
    outcome: str
    margins: tuple[Margin, ...]

    @property
    def closest(self) -> Margin | None:
        """The margin of least normalised size, None without margins."""
        return min(self.margins, key=lambda m: m.normalised, default=None)

    @property
    def name(self) -> str:
        """ "object 3" or "dropped lidar 7"."""
        if self.object_id is not None:
            return f"object {self.object_id}"
        return f"dropped {self.stream} {self.index}"

    def to_json(self) -> dict:
        return {
            "frame_id": self.frame_id,
            "object_id": self.object_id,
            "stream": self.stream,
            "index": self.index,
            "class_name": self.class_name,
            "outcome": self.outcome,
            "margins": [m.to_json() for m in self.margins],
        }


def frame_calls(
    result: FusionResult, config: FusionConfig, recorded: RecordedFusion | None = None
) -> list[Call]:
    """The calls of a frame's fusion ``result`` made under ``config``; ``recorded``: the
    frame's decision inputs (None for a record older than version 3)."""
    margins = _Margins(result, config, recorded)
    calls = []
    for obj in result.objects:
        p = obj.provenance
        stream, index = (
            ("camera", p.camera_index) if p.lidar_index is None else ("lidar", p.lidar_index)
        )
        calls.append(
            Call(
                result.frame_id,
                obj.object_id,
                stream,
                int(index),
                obj.class_name,
                str(p.rule),
                margins.of_object(p),
            )
        )
    fused = set(config.decisions.classes)
    for candidate in result.dropped:
        if candidate.class_name not in fused:
            continue
        found = (
            margins.of_lidar(candidate.index, candidate.score)
            if candidate.stream == "lidar"
            else margins.of_camera(candidate.index, candidate.score)
        )
        calls.append(
            Call(
                result.frame_id,
                None,
                candidate.stream,
                candidate.index,
                candidate.class_name,
                "dropped",
                found,
            )
        )
    return calls


def run_calls(run: RecordedRun, frame_ids: list[str] | None = None) -> list[Call]:
    """The calls of a run's frames (default all), in frame order."""
    return [call for f in frame_ids or run.folder.frame_ids() for call in recorded_calls(run, f)]


def recorded_calls(run: RecordedRun, frame_id: str) -> list[Call]:
    """The calls of one frame of a run, as its record has them."""
    record = run.folder.read_record(frame_id)
    recorded = None if record.decision_inputs is None else run.frame(frame_id)
    return frame_calls(record.result, run.config, recorded)


def run_frame_calls(folder: RunFolder, dataset: KittiDataset, frame_id: str) -> list[Call]:
    """The calls of one frame of the run in ``folder`` over ``dataset``."""
    return recorded_calls(RecordedRun(folder, dataset), frame_id)


def review_queue(calls: list[Call]) -> list[Call]:
    """The calls that have margins, closest first (then by frame and object)."""
    ranked = [c for c in calls if c.closest is not None]
    return sorted(
        ranked,
        key=lambda c: (c.closest.normalised, c.frame_id, c.object_id is None, c.object_id or 0),
    )


class _Margins:
    """The margins of one frame's inputs."""

    def __init__(self, result: FusionResult, config: FusionConfig, recorded: RecordedFusion | None):
        self.config, self.recorded = config, recorded
        self.matches = [
            Match(
                o.provenance.camera_index, o.provenance.lidar_index, o.provenance.match_distance_m
            )
            for o in result.objects
            if o.provenance.rule == Rule.MATCHED
        ]
        self.distances = None
        if recorded is not None:
            lifted = recorded.lifted
            self.camera = [i for i in recorded.camera_rows if lifted[int(i)].supported]
            self.lidar = [int(j) for j in recorded.lidar_rows]
            self.distances = center_distances(
                np.array([lifted[i].center for i in self.camera]).reshape(-1, 3),
                recorded.detections.class_name[self.camera],
                recorded.boxes.center[self.lidar],
                recorded.boxes.class_name[self.lidar],
                config.matching,
            )
            self.occluders = recorded.occluders(self.matches)

    def of_object(self, provenance) -> tuple[Margin, ...]:
        if provenance.rule == Rule.MATCHED:
            return (self._distance(provenance.match_distance_m),)
        if provenance.rule == Rule.RESCUED:
            return self.of_lidar(provenance.lidar_index, provenance.lidar_score)
        return self.of_camera(provenance.camera_index, provenance.camera_score)

    def of_lidar(self, index: int, score: float) -> tuple[Margin, ...]:
        decisions = self.config.decisions
        found = []
        nearest = self._nearest(lidar=index)
        if nearest is not None:
            found.append(nearest)
        if not decisions.rescue:
            return tuple(found)
        seen = None if self.recorded is None else self.recorded.visibility(index, self.occluders)
        if seen is None:
            return tuple(found)
        key, threshold = rescue_threshold(decisions, seen)
        found.append(Margin(f"decisions.{key}", "LiDAR score", "", score, threshold))
        low, high = sorted((decisions.rescue_min_score, decisions.rescue_occluded_min_score))
        if low <= score < high:  # the camera's view chose the threshold that decided
            found.append(
                Margin(
                    "decisions.hidden_min_fraction",
                    "hidden fraction",
                    "",
                    seen.hidden_fraction,
                    decisions.hidden_min_fraction,
                )
            )
            found.append(
                Margin(
                    "decisions.camera_min_height_px",
                    "projected height",
                    "px",
                    seen.height_px,
                    decisions.camera_min_height_px,
                )
            )
        return tuple(found)

    def of_camera(self, index: int, score: float) -> tuple[Margin, ...]:
        decisions = self.config.decisions
        found = []
        nearest = self._nearest(camera=index)
        if nearest is not None:
            found.append(nearest)
        if decisions.override:
            found.append(
                Margin(
                    "decisions.override_min_score",
                    "camera score",
                    "",
                    score,
                    decisions.override_min_score,
                )
            )
        return tuple(found)

    def _distance(self, distance: float) -> Margin:
        limit = self.config.matching.match_distance_m
        return Margin("matching.match_distance_m", "centre distance", "m", distance, limit)

    def _nearest(self, camera: int | None = None, lidar: int | None = None) -> Margin | None:
        """The distance of an unmatched input to the nearest compatible centre of the other
        stream; None without decision inputs or such a centre."""
        if self.distances is None:
            return None
        if camera is not None:
            if camera not in self.camera:
                return None
            row = self.distances[self.camera.index(camera)]
        else:
            row = self.distances[:, self.lidar.index(lidar)]
        finite = row[np.isfinite(row)]
        if not len(finite) or not math.isfinite(float(finite.min())):
            return None
        return self._distance(float(finite.min()))


def object_queue(calls: list[Call]) -> tuple[int, ...]:
    """The ids of a frame's fused objects by their closest margin, closest first."""
    return tuple(c.object_id for c in review_queue(calls) if c.object_id is not None)


def review_order(queue: tuple[int, ...], ids: list[int]) -> tuple[int, ...]:
    """``ids`` (a frame's labels) in the order a reviewer visits them: those of the ``queue``
    first, in its order, then the others (labels added by hand) as given."""
    present = set(ids)
    queued = [i for i in queue if i in present]
    return (*queued, *(i for i in ids if i not in set(queued)))


def step(order: tuple[int, ...], current: int | None, delta: int) -> int | None:
    """The id ``delta`` places after ``current`` in ``order``, wrapping around; the first when
    ``current`` is not in it; None for an empty order."""
    if not order:
        return None
    if current not in order:
        return order[0]
    return order[(order.index(current) + delta) % len(order)]


def frames_by_margin(calls: list[Call], frame_ids: list[str]) -> list[str]:
    """``frame_ids`` in the order the review queue first reaches them (its closest call first),
    then those with no call, as given."""
    first = {}
    for call in review_queue(calls):
        first.setdefault(call.frame_id, len(first))
    return sorted(frame_ids, key=lambda f: (f not in first, first.get(f, 0)))


def expected_corrections(result: FusionResult) -> float:
    """The corrections a frame's decisions are expected to need from their fused probabilities:
    each kept candidate wrong with 1 − p (a rejection), each dropped one right with p (an
    addition); 0 for a result without a ranking."""
    return float(
        sum(
            1 - float(c.box.score[0]) if c.object_id is not None else float(c.box.score[0])
            for c in result.ranked
        )
    )


def frames_by_expected_corrections(results: dict[str, FusionResult]) -> list[str]:
    """The frames of ``results`` (frame id → its fusion), most expected corrections first."""
    return sorted(results, key=lambda f: (-expected_corrections(results[f]), f))
