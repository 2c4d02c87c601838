"""A sequence run's review progress per track, for the report's sequence page.

Read from each frame's review file: the review state of every track's object in every frame,
and the journal entries by operation name (``op``), whatever operations the journal holds, so
that a new operation shows up under its own name. An entry is a *track operation* when an
argument names a track (a key with ``track`` in it: ``track_id``, ``tracks`` …), a *frame
operation* otherwise; the history's gestures (undo, redo, groups, checkpoints) are counted apart.
A track's corrections are the frame operations on its objects (``label_id`` an object of the
track in that frame) and the track operations naming its id.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field

from fusion_core.annotation import batch
from fusion_core.annotation.journal import BEGIN_GROUP, CHECKPOINT, END_GROUP, REDO, UNDO
from fusion_core.annotation.labels import ReviewState
from fusion_core.annotation.review_file import read_review
from fusion_core.errors import FusionReviewError
from fusion_core.runs import RunFolder
from fusion_core.runs.sequence_tracks import SequenceTracks

GESTURES = frozenset({UNDO, REDO, BEGIN_GROUP, END_GROUP, CHECKPOINT})


@dataclass(frozen=True, slots=True)
class TrackProgress:
    """One track's review: ``states`` its objects' review states over its frames (a frame
    without a review file: ``unreviewed``), ``corrections`` the operations on it by name."""

    track_id: int
    class_name: str
    frames: int
    states: Counter = field(default_factory=Counter)
    corrections: Counter = field(default_factory=Counter)

    @property
    def reviewed_frames(self) -> int:
        return self.frames - self.states[ReviewState.UNREVIEWED.value]

    @property
    def reviewed(self) -> bool:
        """Every frame of the track has its object reviewed."""
        return self.reviewed_frames == self.frames


@dataclass(frozen=True, slots=True)
class SequenceReview:
    """The sequence's review: each track's progress, the journal's entries by name split into
    ``track_operations``, ``frame_operations`` and ``gestures``, and the frames whose review
    file could not be read (``unreadable``: frame id → why)."""

    tracks: tuple[TrackProgress, ...]
    track_operations: Counter
    frame_operations: Counter
    gestures: Counter
    unreadable: dict[str, str]

    @property
    def reviewed_tracks(self) -> int:
        return sum(t.reviewed for t in self.tracks)


def names_a_track(args: dict) -> bool:
    """Whether an entry's ``args`` name a track (a key with ``track`` in it)."""
    return any("track" in str(key) for key in args)


def sequence_review(
    run: RunFolder, tracks: SequenceTracks, frame_ids: Sequence[str]
) -> SequenceReview:
    """The review progress of ``tracks`` over the run's ``frame_ids`` (their frames there)."""
    shown = {int(f) for f in frame_ids}
    objects = {
        (f, o): t.track_id
        for t in tracks.tracks
        for f, o in zip(t.frames, t.object_ids, strict=True)
        if f in shown
    }
    held = Counter(objects.values())
    progress = {
        t.track_id: TrackProgress(t.track_id, t.class_name, held[t.track_id])
        for t in tracks.tracks
        if held[t.track_id]
    }
    review = SequenceReview(tuple(progress.values()), Counter(), Counter(), Counter(), {})
    for frame_id in frame_ids:
        frame = int(frame_id)
        states = _read_frame(run, frame_id, review, progress, objects)
        for (f, object_id), track_id in objects.items():
            if f == frame:
                state = states.get(object_id, ReviewState.UNREVIEWED.value)
                progress[track_id].states[state] += 1
    return review


def _read_frame(run, frame_id, review, progress, objects) -> dict[int, str]:
    """Count one frame's journal into ``review`` and ``progress``; its labels' states by id
    (none without a readable review file)."""
    path = batch.current(run.review_path(frame_id))
    if not path.is_file():
        return {}
    try:
        stored = read_review(path)
    except FusionReviewError as error:
        review.unreadable[frame_id] = str(error)
        return {}
    for entry in stored.journal:
        if entry.op in GESTURES:
            review.gestures[entry.op] += 1
            continue
        if names_a_track(entry.args):
            review.track_operations[entry.op] += 1
            track_id = entry.args.get("track_id")
        else:
            review.frame_operations[entry.op] += 1
            track_id = objects.get((int(frame_id), entry.args.get("label_id")))
        if track_id in progress:
            progress[track_id].corrections[entry.op] += 1
    return {lab.label_id: lab.state.value for lab in stored.review.labels}
