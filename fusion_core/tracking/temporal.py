"""The temporal rule: what neighbouring frames say of a frame's candidates.

A candidate that its frame alone drops is kept, by the rule ``track-confirmed``, when its track
holds confident boxes in neighbouring frames: at least ``min_confirming`` kept boxes of fused
probability ≥ ``confident_probability`` within ``window_s`` of it. A kept object whose track is
absent from every other frame within ``window_s`` is a ``flicker``: seen once among frames that
do not see it.

Every candidate's :class:`TemporalEvidence` records what the rule reads of it (its track's boxes
within :data:`RECORDED_WINDOW_S`), so that the rule decides again from the evidence alone,
exactly, under other settings (a what-if sweep). The evidence is tracked with
``confirm_hits = 1``: every candidate has a track, the rule itself says which tracks count.

The settings are a fusion config's ``temporal`` section (:class:`~fusion_core.config.
TemporalConfig`, each default argued there).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from fusion_core.config import TEMPORAL_MAX_WINDOW_S, TemporalConfig
from fusion_core.model import Boxes3D, FusionResult, Rule
from fusion_core.tracking.config import TrackerConfig
from fusion_core.tracking.tracker import TrackSet, track

TRACK_CONFIRMED = Rule.TRACK_CONFIRMED.value
FLICKER = "flicker"
#: the config keys of the temporal rule, decided again from the recorded evidence
TEMPORAL_KEYS = (
    "temporal.enabled",
    "temporal.window_s",
    "temporal.min_confirming",
    "temporal.confident_probability",
)
#: how far each candidate's evidence reaches: a sweep of ``window_s`` up to it is exact
RECORDED_WINDOW_S = TEMPORAL_MAX_WINDOW_S
#: offsets are multiples of the frame period: a window of 0.3 s holds the frames 0.3 s away
_EPS = 1e-9


@dataclass(frozen=True, slots=True)
class Neighbour:
    """A box of the candidate's track in another frame: its time offset (seconds, negative
    before), fused probability and whether its frame kept it."""

    offset_s: float
    frame: int
    probability: float
    kept: bool


@dataclass(frozen=True, slots=True)
class TemporalEvidence:
    """What the rule reads of one candidate: ``frame``, its ``index`` among the frame's
    candidates, whether the frame ``kept`` it, its ``track_id``, its track's boxes in the other
    frames within :data:`RECORDED_WINDOW_S` (``neighbours``), and the other frames within it
    (``frames_near``)."""

    frame: int
    index: int
    kept: bool
    track_id: int
    neighbours: tuple[Neighbour, ...]
    frames_near: tuple[tuple[float, int], ...]

    def confirming(self, settings: TemporalConfig) -> tuple[int, ...]:
        """The frames whose box confirms the candidate under ``settings``: kept, confident and
        within ``window_s``."""
        return tuple(
            n.frame
            for n in self.neighbours
            if n.kept and n.probability >= settings.confident_probability and _within(n, settings)
        )

    def lone_among(self, settings: TemporalConfig) -> tuple[int, ...]:
        """The other frames within ``window_s`` if the track has a box in none of them, else
        none."""
        if any(_within(n, settings) for n in self.neighbours):
            return ()
        return tuple(f for offset, f in self.frames_near if abs(offset) <= settings.window_s + _EPS)


def _within(neighbour: Neighbour, settings: TemporalConfig) -> bool:
    return abs(neighbour.offset_s) <= settings.window_s + _EPS


@dataclass(frozen=True, slots=True)
class TemporalCall:
    """One call of the rule: the candidate's evidence, the rule (:data:`TRACK_CONFIRMED` or
    :data:`FLICKER`) and the frames it rests on (confirming frames, or frames without the
    track)."""

    evidence: TemporalEvidence
    rule: str
    frames: tuple[int, ...]


def own_decisions(result: FusionResult) -> FusionResult:
    """The result as its frame alone decided it: without the objects the temporal rule added
    and without track ids (a sequence pass's additions, :mod:`fusion_core.runs.sequence_pass`)."""
    objects = tuple(
        replace(o, track_id=None)
        for o in result.objects
        if o.provenance.rule is not Rule.TRACK_CONFIRMED
    )
    return replace(result, objects=objects)


def kept_candidates(results: Sequence[FusionResult]) -> tuple[list[Boxes3D], list[np.ndarray]]:
    """Each frame's candidates (its ranking's boxes, scored by fused probability) and (N_t,)
    bool which of them the frame kept; a result without a ranking ranks its decisions, all
    kept."""
    candidates = [r.ranked_boxes() for r in results]
    kept = [
        np.array([c.object_id is not None for c in r.ranked], bool)
        if r.ranked
        else np.ones(len(r.objects), bool)
        for r in results
    ]
    return candidates, kept


def temporal_evidence(
    frames: Sequence[Boxes3D],
    kept: Sequence[np.ndarray],
    world_from_rect: np.ndarray,
    frame_ids: Sequence[int],
    config: TrackerConfig | None = None,
) -> tuple[TrackSet, tuple[TemporalEvidence, ...]]:
    """Track every candidate (``frames``: each frame's candidate boxes, their ``score`` the
    fused probability; ``kept``: (N_t,) bool, which the frame kept) and gather each one's
    evidence."""
    config = replace(config or TrackerConfig(), confirm_hits=1)
    tracks = track(frames, world_from_rect, config, frame_ids=frame_ids)
    period = config.frame_period_s
    ids = list(tracks.frame_ids)
    near = {
        f: tuple(
            ((g - f) * period, g)
            for g in ids
            if g != f and abs(g - f) * period <= RECORDED_WINDOW_S + _EPS
        )
        for f in ids
    }
    boxes_of = {
        t.track_id: [
            (f, float(frames[ids.index(f)].score[i]), bool(kept[ids.index(f)][i]))
            for f, i in zip(t.frames, t.indices, strict=True)
        ]
        for t in tracks.tracks
    }
    evidence = []
    for position, frame in enumerate(ids):
        for index, track_id in enumerate(tracks.ids[position]):
            neighbours = tuple(
                Neighbour((f - frame) * period, f, p, k)
                for f, p, k in boxes_of[int(track_id)]
                if f != frame and abs(f - frame) * period <= RECORDED_WINDOW_S + _EPS
            )
            is_kept = bool(kept[position][index])
            evidence.append(
                TemporalEvidence(frame, index, is_kept, int(track_id), neighbours, near[frame])
            )
    return tracks, tuple(evidence)


def decide(
    evidence: Sequence[TemporalEvidence], settings: TemporalConfig | None = None
) -> tuple[TemporalCall, ...]:
    """The rule's calls: each dropped candidate it keeps (none when not ``enabled``), each kept
    object that flickers."""
    settings = settings or TemporalConfig()
    calls = []
    for e in evidence:
        if e.kept:
            lone = e.lone_among(settings)
            if lone:
                calls.append(TemporalCall(e, FLICKER, lone))
            continue
        confirming = e.confirming(settings)
        if settings.enabled and len(confirming) >= settings.min_confirming:
            calls.append(TemporalCall(e, TRACK_CONFIRMED, confirming))
    return tuple(calls)
