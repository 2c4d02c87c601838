"""Qt-free: the tracks the Track menu offers to choose from, nearest first — for the selected
label to join (those with a box in the neighbouring frames and none in its own) and for the
selected track to merge into (those sharing no frame with it).

Near is the bird's-eye distance in the tracking frame (ego motion removed) between a box and
where the other track would be in its frame: interpolated between its boxes on either side, or
carried at its velocity beyond its ends (:func:`~fusion_core.annotation.tracks.filled`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from fusion_core.annotation.labels import Label
from fusion_core.annotation.tracks import filled
from fusion_core.errors import OperationError
from fusion_core.tracking.world import to_tracking
from reviewer.track_view import TrackRow, TrackTimeline

#: the frames either side of a label where a track it may join has a box: 1 s at 10 Hz, the
#: time over which a track's velocity carries it well
JOIN_REACH_FRAMES = 10


@dataclass(frozen=True, slots=True)
class TrackChoice:
    """A track offered: ``track_id``, its ``class_name`` (most frequent), ``distance_m`` (the
    bird's-eye distance in the tracking frame between the box it is for and where the track
    would be in that box's frame) and ``nearest``, the frame of its box nearest in time."""

    track_id: int
    class_name: str
    distance_m: float
    nearest: str

    def describe(self) -> str:
        return (
            f"Track {self.track_id} ({self.class_name}): {self.distance_m:.1f} m off, its "
            f"nearest box in frame {self.nearest}"
        )


@dataclass(frozen=True, slots=True)
class TrackStates:
    """The tracks of ``timeline`` in the tracking frame: ``labels`` each frame's labels as they
    stand, ``poses`` (T, 4, 4) each frame's rect → the tracking frame, in ``timeline.frame_ids``
    order."""

    timeline: TrackTimeline
    labels: Mapping[str, Sequence[Label]]
    poses: np.ndarray

    def state(self, frame_id: str, box7: np.ndarray) -> np.ndarray:
        """(7,) the tracking-frame state of a rect box of frame ``frame_id``."""
        index = self.timeline.frame_ids.index(frame_id)
        return to_tracking(np.asarray(box7)[None], self.poses[index])[0]

    def of(self, row: TrackRow) -> dict[str, np.ndarray]:
        """Frame id → (7,) the state of the track's box there."""
        return {f: self.state(f, box7) for f, box7 in row.boxes(self.labels).items()}

    def join_choices(self, frame_id: str, box7: np.ndarray) -> list[TrackChoice]:
        """The tracks a label of frame ``frame_id`` with rect box ``box7`` may join: those with
        a box within :data:`JOIN_REACH_FRAMES` of the frame and none in it, nearest first."""
        here = self.state(frame_id, box7)
        choices = []
        for row in self.timeline.rows:
            nearest = _nearest(row.frames, [frame_id])
            if abs(int(nearest) - int(frame_id)) <= JOIN_REACH_FRAMES and nearest != frame_id:
                states = self.of(row)
                distance = _distance(states, frame_id, here)
                choices.append(TrackChoice(row.track_id, row.classes[0], distance, nearest))
        return sorted(choices, key=lambda c: (c.distance_m, c.track_id))

    def merge_choices(self, track_id: int) -> list[TrackChoice]:
        """The tracks track ``track_id`` may merge into (sharing no frame with it), nearest
        first: where each would be at the track's end nearest to it, or the track at its end
        nearest to the track, whichever is nearer (a short track's velocity is a poor guide)."""
        row = self.timeline.row(track_id)
        if row is None:
            raise OperationError(f"no frame holds track {track_id}")
        states = self.of(row)
        choices = []
        for other in self.timeline.rows:
            if other.track_id == track_id or set(other.frames) & set(row.frames):
                continue
            theirs = self.of(other)
            end, their_end = _nearest(row.frames, other.frames), _nearest(other.frames, row.frames)
            distance = min(
                _distance(states, their_end, theirs[their_end]),
                _distance(theirs, end, states[end]),
            )
            choices.append(TrackChoice(other.track_id, other.classes[0], distance, their_end))
        return sorted(choices, key=lambda c: (c.distance_m, c.track_id))


def _nearest(frames: Sequence[str], to: Sequence[str]) -> str:
    """The frame of ``frames`` nearest in time to any of ``to``."""
    return min(frames, key=lambda f: (min(abs(int(f) - int(g)) for g in to), f))


def _distance(states: dict[str, np.ndarray], frame_id: str, state: np.ndarray) -> float:
    """Metres, bird's-eye, between ``state`` (of frame ``frame_id``) and where the track of
    ``states`` (frame id → state, ``frame_id`` not among them) would be in that frame."""
    predicted = filled(states, int(frame_id))
    return float(np.linalg.norm(predicted[[0, 2]] - state[[0, 2]]))
