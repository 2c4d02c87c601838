"""Multi-object tracking of a sequence's 3D boxes in the tracking frame (ego motion removed).

:func:`track` runs a constant-velocity Kalman filter per object (:mod:`.kalman`), associates
each frame's boxes of a class to the predicted tracks of that class by the Mahalanobis distance
of their ground positions, gated at χ² and assigned optimally (Hungarian), starts a track from
every box left over and ends one after ``max_coast_s`` without a box. It works offline, over a
whole sequence: a track that reaches ``confirm_hits`` boxes (and, where the scores are
probabilities, whose boxes' mean reaches ``min_track_probability``) keeps all of them from its
first frame on; one that never does is dropped, and its boxes get no track.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linear_sum_assignment

from fusion_core.kitti import SequenceBoxes
from fusion_core.model import Boxes3D, FusionResult
from fusion_core.tracking import kalman
from fusion_core.tracking.config import TrackerConfig
from fusion_core.tracking.world import to_tracking, tracking_from_rect

#: the rule named for a frame's object when the caller names none
DETECTED = "detected"
#: no track: the id of a box that belongs to no kept track
NO_TRACK = -1


@dataclass(frozen=True, slots=True)
class Track:
    """One object through the sequence and how each of its frames came about.

    ``frames``: the frame ids where it has a box (its hits), increasing; ``indices``: that box's
    index among the frame's input boxes; ``rules``: the rule that made each of those boxes.
    ``missed``: frames inside its life where it had no box (gaps, and the coasting after its
    last box); ``flipped``: frames whose box pointed against the track and was turned by π to
    be filtered. ``states``: (hits, 10) the filtered state after each box,
    ``(x, y, z, θ, l, w, h, vx, vy, vz)`` in the tracking frame (:mod:`.world`).
    """

    track_id: int
    class_name: str
    frames: tuple[int, ...]
    indices: tuple[int, ...]
    rules: tuple[str, ...]
    missed: tuple[int, ...]
    flipped: tuple[int, ...]
    states: np.ndarray = field(repr=False)

    @property
    def hits(self) -> int:
        return len(self.frames)

    @property
    def misses(self) -> int:
        return len(self.missed)


@dataclass(frozen=True, slots=True)
class TrackSet:
    """The tracks of a sequence and, per frame, the track id of each input box.

    ``frame_ids``: (T,) the frames tracked; ``ids``: per frame, (N_t,) int64 the track id of each
    of its input boxes, :data:`NO_TRACK` for a box no kept track holds.
    """

    tracks: tuple[Track, ...]
    frame_ids: tuple[int, ...]
    ids: tuple[np.ndarray, ...] = field(repr=False)

    def ids_in(self, frame_id: int) -> np.ndarray:
        """(N,) the track id of each input box of frame ``frame_id``."""
        return self.ids[self.frame_ids.index(frame_id)]

    def tracked_boxes(self, frames: Sequence[Boxes3D]) -> SequenceBoxes:
        """The input boxes ``frames`` (as given to :func:`track`) that a track holds, each with
        its frame and track id."""
        held = [ids >= 0 for ids in self.ids]
        return SequenceBoxes(
            np.repeat(self.frame_ids, [int(h.sum()) for h in held]).astype(np.int64),
            np.concatenate([ids[h] for ids, h in zip(self.ids, held, strict=True)]),
            Boxes3D.concatenate([b[h] for b, h in zip(frames, held, strict=True)]),
        )


@dataclass(slots=True)
class _Growing:
    """A track while the sequence is read."""

    class_name: str
    frames: list[int] = field(default_factory=list)
    indices: list[int] = field(default_factory=list)
    rules: list[str] = field(default_factory=list)
    missed: list[int] = field(default_factory=list)
    flipped: list[int] = field(default_factory=list)
    states: list[np.ndarray] = field(default_factory=list)
    scores: list[float] = field(default_factory=list)
    coasting: int = 0

    def add(self, frame_id: int, index: int, rule: str, score: float, state: np.ndarray) -> None:
        """The track's box of frame ``frame_id`` and its state after it."""
        self.frames.append(frame_id)
        self.indices.append(index)
        self.rules.append(rule)
        self.scores.append(score)
        self.states.append(state.copy())
        self.coasting = 0


def track(
    frames: Sequence[Boxes3D],
    world_from_rect: np.ndarray,
    config: TrackerConfig | None = None,
    frame_ids: Sequence[int] | None = None,
    rules: Sequence[Sequence[str]] | None = None,
) -> TrackSet:
    """Track the boxes of consecutive frames.

    ``frames``: each frame's boxes, rect frame of that frame. ``world_from_rect``: (T, 4, 4) each
    frame's rect → a world frame (ego poses composed with the calibration). ``frame_ids``: the
    frames' ids, increasing (default 0 … T−1); a gap counts its frame periods. ``rules``: per
    frame, the rule that made each box (default :data:`DETECTED`).
    """
    config = config or TrackerConfig()
    ids = list(range(len(frames))) if frame_ids is None else [int(i) for i in frame_ids]
    poses = tracking_from_rect(world_from_rect)
    if not len(frames) == len(poses) == len(ids):
        raise ValueError(
            f"frames, world_from_rect and frame_ids differ in length: "
            f"{len(frames)}, {len(poses)}, {len(ids)}"
        )
    if any(b <= a for a, b in zip(ids, ids[1:], strict=False)):
        raise ValueError(f"frame_ids must increase, got {ids}")
    state = _Live()
    previous = None
    for t, (boxes, pose, frame_id) in enumerate(zip(frames, poses, ids, strict=True)):
        model = kalman.NoiseModel.of(config, 1 if previous is None else frame_id - previous)
        previous = frame_id
        frame_rules = [DETECTED] * len(boxes) if rules is None else list(rules[t])
        if len(frame_rules) != len(boxes):
            raise ValueError(f"frame {frame_id}: {len(frame_rules)} rules for {len(boxes)} boxes")
        state.step(frame_id, boxes, to_tracking(boxes.array7, pose), frame_rules, model, config)
    return _track_set(state.ended + state.tracks, ids, [len(b) for b in frames], config)


class _Live:
    """The live tracks while a sequence is read, their filter arrays parallel to ``tracks``,
    and the tracks that ended."""

    def __init__(self):
        self.tracks: list[_Growing] = []
        self.ended: list[_Growing] = []
        self.states = np.zeros((0, kalman.STATE_SIZE))
        self.covariances = np.zeros((0, kalman.STATE_SIZE, kalman.STATE_SIZE))

    def step(
        self,
        frame_id: int,
        boxes: Boxes3D,
        measured: np.ndarray,
        rules: list[str],
        model: kalman.NoiseModel,
        config: TrackerConfig,
    ) -> None:
        """One frame: predict, associate, update the matched tracks, age the others, end those
        past ``max_coast_s``, start a track from every box left over (``measured``: (N, 7) the
        frame's boxes as tracking-frame states)."""
        if self.tracks:
            self.states, self.covariances = kalman.predict(self.states, self.covariances, model)
        rows, cols = _associate(
            self.states,
            self.covariances,
            self.tracks,
            measured,
            boxes.class_name,
            model,
            config.gate_chi2,
        )
        aligned, flipped = kalman.align_heading(measured[cols], self.states[rows, kalman.HEADING])
        self.states[rows], self.covariances[rows] = kalman.update(
            self.states[rows], self.covariances[rows], aligned, model
        )
        for row, col, turned in zip(rows, cols, flipped, strict=True):
            grown = self.tracks[row]
            grown.add(frame_id, int(col), rules[col], float(boxes.score[col]), self.states[row])
            if turned:
                grown.flipped.append(frame_id)
        unmatched = np.ones(len(self.tracks), bool)
        unmatched[rows] = False
        for row in np.flatnonzero(unmatched):
            self.tracks[row].missed.append(frame_id)
            self.tracks[row].coasting += 1
        keep = np.array([g.coasting <= config.max_coast_frames for g in self.tracks], bool)
        self.ended += [g for g, k in zip(self.tracks, keep, strict=True) if not k]
        self.tracks = [g for g, k in zip(self.tracks, keep, strict=True) if k]
        new = np.setdiff1d(np.arange(len(boxes)), cols)
        born = np.concatenate([measured[new], np.zeros((len(new), 3))], axis=1)
        for col, state in zip(new, born, strict=True):
            grown = _Growing(str(boxes.class_name[col]))
            grown.add(frame_id, int(col), rules[col], float(boxes.score[col]), state)
            self.tracks.append(grown)
        self.states = np.concatenate([self.states[keep], born])
        initial = np.repeat(model.initial[None], len(new), 0)
        self.covariances = np.concatenate([self.covariances[keep], initial])


def _associate(
    states: np.ndarray,
    covariances: np.ndarray,
    live: list[_Growing],
    measured: np.ndarray,
    class_names: np.ndarray,
    model: kalman.NoiseModel,
    gate: float,
) -> tuple[np.ndarray, np.ndarray]:
    """The (track row, box column) pairs: same class, within the gate, assigned at the least
    total squared Mahalanobis distance."""
    if not live or not len(measured):
        return np.zeros(0, int), np.zeros(0, int)
    distance = kalman.ground_mahalanobis(states, covariances, measured, model)
    track_classes = np.array([g.class_name.lower() for g in live])
    allowed = track_classes[:, None] == np.char.lower(class_names.astype(str))[None, :]
    allowed &= distance <= gate
    cost = np.where(allowed, distance, gate * 10 + 1)
    rows, cols = linear_sum_assignment(cost)
    keep = allowed[rows, cols]
    return rows[keep], cols[keep]


def _track_set(
    grown: list[_Growing], frame_ids: list[int], counts: list[int], config: TrackerConfig
) -> TrackSet:
    kept = sorted(
        (
            g
            for g in grown
            if len(g.frames) >= config.confirm_hits
            and (
                config.min_track_probability == 0
                or np.mean(g.scores) >= config.min_track_probability
            )
        ),
        key=lambda g: (g.frames[0], g.indices[0]),
    )
    position = {frame_id: t for t, frame_id in enumerate(frame_ids)}
    ids = [np.full(n, NO_TRACK, np.int64) for n in counts]
    tracks = []
    for track_id, g in enumerate(kept):
        for frame_id, index in zip(g.frames, g.indices, strict=True):
            ids[position[frame_id]][index] = track_id
        tracks.append(
            Track(
                track_id,
                g.class_name,
                tuple(g.frames),
                tuple(g.indices),
                tuple(g.rules),
                tuple(g.missed),
                tuple(g.flipped),
                np.array(g.states),
            )
        )
    return TrackSet(tuple(tracks), tuple(frame_ids), tuple(ids))


def track_results(
    results: Sequence[FusionResult],
    world_from_rect: np.ndarray,
    config: TrackerConfig | None = None,
    frame_ids: Sequence[int] | None = None,
) -> TrackSet:
    """Track the fused objects of consecutive frames' results, each frame's rule the one its
    provenance names: ``ids[t][k]`` is the track of ``results[t].objects[k]``."""
    return track(
        [r.boxes() for r in results],
        world_from_rect,
        config,
        frame_ids=frame_ids,
        rules=[[o.provenance.rule.value for o in r.objects] for r in results],
    )
