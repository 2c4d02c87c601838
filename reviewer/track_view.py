"""Qt-free: a sequence run's tracks as the timeline and the track panel show them — which
tracks, the frames that hold each after review, its gaps and flickers, and the selected track's
trail in the bird's-eye view.

A track's frames are those whose exported labels carry its ``track_id`` as the reviews stand
(a deleted track's rejected labels hold no frame); its rules and flickers are what the run's
sequence pass recorded (``tracks.json``). Frame ids are the sequence's frame numbers.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from fusion_core.annotation import batch
from fusion_core.annotation.labels import Label, ReviewState
from fusion_core.annotation.review import FrameReview
from fusion_core.annotation.review_file import read_review, review_path
from fusion_core.errors import FusionReviewError, OperationError
from fusion_core.geometry import bev_corners
from fusion_core.runs import RunFolder
from fusion_core.runs.sequence_tracks import SequenceTracks
from fusion_core.tracking.world import to_rect, to_tracking

#: what a cell of the timeline is: the track's label is there, a gap inside its span, a frame
#: where its object is a flicker (a label there or not), nothing
HELD, GAP, FLICKER = "held", "gap", "flicker"


@dataclass(frozen=True, slots=True)
class TrackRow:
    """One track: ``labels`` frame id → the label id holding it there (frame order),
    ``classes`` the labels' classes (most frequent first), ``size_lwh_m`` the median
    l × w × h of its boxes, ``gaps`` the frames inside its span without a label of it,
    ``flickers`` the frames the sequence pass called a flicker, ``rules`` frame id → the rule
    that made its object there, ``keyframes`` the frames whose label a person has reviewed
    (accepted, corrected or added)."""

    track_id: int
    labels: dict[str, int]
    classes: tuple[str, ...]
    size_lwh_m: tuple[float, float, float]
    gaps: tuple[str, ...]
    flickers: tuple[str, ...]
    rules: dict[str, str]
    keyframes: tuple[str, ...] = ()

    @property
    def frames(self) -> tuple[str, ...]:
        return tuple(self.labels)

    def cell(self, frame_id: str) -> str | None:
        """What the timeline shows at ``frame_id``: :data:`FLICKER`, :data:`HELD`,
        :data:`GAP` or None."""
        if frame_id in self.flickers:
            return FLICKER
        if frame_id in self.labels:
            return HELD
        return GAP if frame_id in self.gaps else None

    def gap_around(self, frame_id: str, frame_ids: Sequence[str]) -> tuple[str, str] | None:
        """The keyframes (start, end) of the gap ``frame_id`` lies in (None: it is in none)."""
        if frame_id not in self.gaps:
            return None
        before = [f for f in frame_ids if f < frame_id and f in self.labels]
        after = [f for f in frame_ids if f > frame_id and f in self.labels]
        return before[-1], after[0]

    def keyframe_before(self, frame_id: str) -> str:
        """The track's last keyframe before ``frame_id`` (a frame of it), with frames between
        to interpolate; :class:`OperationError` where there is none."""
        if frame_id not in self.labels:
            raise OperationError(f"frame {frame_id} holds no box of track {self.track_id}")
        before = [f for f in self.keyframes if f < frame_id]
        if not before:
            raise OperationError(
                f"track {self.track_id} has no keyframe before frame {frame_id}: accept or "
                "correct its box in an earlier frame first"
            )
        if int(frame_id) - int(before[-1]) < 2:
            raise OperationError(
                f"track {self.track_id}: its keyframe {before[-1]} is the frame before "
                f"{frame_id}: no frame between to interpolate"
            )
        return before[-1]

    def boxes(self, labels: Mapping[str, Sequence[Label]]) -> dict[str, np.ndarray]:
        """Frame id → (7,) rect box of the track's label there, from each frame's ``labels``."""
        return {
            f: next(lb for lb in labels[f] if lb.label_id == label_id).box.array7[0]
            for f, label_id in self.labels.items()
        }

    def describe(self) -> str:
        """The track panel's text: id, class, frames, size, rules."""
        frames = self.frames
        span = f"{frames[0]}–{frames[-1]}" if frames else "none"
        length, width, height = self.size_lwh_m
        rules = Counter(self.rules.values())
        lines = [
            f"Track {self.track_id}: {' / '.join(self.classes) or '—'}",
            f"frames {span} ({len(frames)} held, {len(self.gaps)} in gaps, "
            f"{len(self.flickers)} flickers)",
            f"size {length:.2f} × {width:.2f} × {height:.2f} m (l × w × h, median)",
            "rules " + (", ".join(f"{r} ×{n}" for r, n in rules.most_common()) or "—"),
        ]
        return "\n".join(lines)


@dataclass(frozen=True, slots=True)
class TrackTimeline:
    """The tracks of a sequence run's frames ``frame_ids`` (increasing), in the order of their
    first frame."""

    frame_ids: tuple[str, ...]
    rows: tuple[TrackRow, ...]

    @classmethod
    def of(
        cls,
        frame_ids: Sequence[str],
        labels: Mapping[str, Sequence[Label]],
        tracks: SequenceTracks | None,
    ) -> TrackTimeline:
        """From each frame's labels as they stand (``labels`` frame id → labels) and the run's
        ``tracks.json`` (None: a run without one; no rules or flickers)."""
        frame_ids = tuple(frame_ids)
        held: dict[int, dict[str, Label]] = {}
        for frame_id in frame_ids:
            for label in labels.get(frame_id, ()):
                if label.track_id is not None and label.exported:
                    held.setdefault(label.track_id, {})[frame_id] = label
        recorded = {} if tracks is None else {t.track_id: t for t in tracks.tracks}
        rows = []
        for track_id, by_frame in held.items():
            first, last = frame_ids.index(min(by_frame)), frame_ids.index(max(by_frame))
            gaps = tuple(f for f in frame_ids[first : last + 1] if f not in by_frame)
            summary = recorded.get(track_id)
            names = {int(f): f for f in frame_ids}
            rules = {} if summary is None else dict(zip(summary.frames, summary.rules, strict=True))
            hwl = np.array([lb.box.array7[0][3:6] for lb in by_frame.values()])
            h, w, length = np.median(hwl, axis=0)
            rows.append(
                TrackRow(
                    track_id,
                    {f: lb.label_id for f, lb in by_frame.items()},
                    tuple(
                        c
                        for c, _n in Counter(
                            lb.class_name for lb in by_frame.values()
                        ).most_common()
                    ),
                    (float(length), float(w), float(h)),
                    gaps,
                    ()
                    if summary is None
                    else tuple(names[f] for f in summary.flickers if f in names),
                    {names[f]: r for f, r in rules.items() if f in names and names[f] in by_frame},
                    tuple(f for f, lb in by_frame.items() if lb.state != ReviewState.UNREVIEWED),
                )
            )
        rows.sort(key=lambda r: (frame_ids.index(r.frames[0]), r.track_id))
        return cls(frame_ids, tuple(rows))

    def row(self, track_id: int | None) -> TrackRow | None:
        return next((r for r in self.rows if r.track_id == track_id), None)

    def track_of(self, frame_id: str, label_id: int | None) -> int | None:
        """The track that label ``label_id`` of frame ``frame_id`` holds (None: none)."""
        return next(
            (
                r.track_id
                for r in self.rows
                if label_id is not None and r.labels.get(frame_id) == label_id
            ),
            None,
        )


def trail_footprints(
    timeline: TrackTimeline, track_id: int, frame_id: str, boxes: Mapping[str, np.ndarray], poses
) -> list[tuple[int, np.ndarray]]:
    """The track's boxes of the other frames as footprints in frame ``frame_id``'s bird's-eye
    view: (frame offset, (4, 2) rect (x, z) corners, m), past first. ``boxes``: frame id → (7,)
    rect box of the track there; ``poses``: (T, 4, 4) each frame's rect → tracking frame, in
    ``timeline.frame_ids`` order."""
    index = timeline.frame_ids.index
    others = sorted((index(f), box7) for f, box7 in boxes.items() if f != frame_id)
    if not others:
        return []
    states = np.concatenate([to_tracking(np.asarray(b)[None], poses[k]) for k, b in others])
    corners = bev_corners(to_rect(states, poses[index(frame_id)]))  # all at once, here
    here = index(frame_id)
    return [(k - here, c) for (k, _box), c in zip(others, corners, strict=True)]


def same_labels(
    before: Mapping[str, Sequence[Label]], after: Mapping[str, Sequence[Label]]
) -> bool:
    """Whether frames' labels ``after`` (frame id → labels) make the timeline and the trails
    of ``before``: the same frames, each with the same labels (ids, tracks, states, classes,
    boxes). A frame's labels read again unchanged are the same tuple, so that a frame shown
    costs the comparison of the two it opened and closed."""
    return before.keys() == after.keys() and all(
        before[f] is after[f] or _held(before[f]) == _held(after[f]) for f in after
    )


def _held(labels: Sequence[Label]) -> list[tuple]:
    """What the timeline and the trails read of a frame's labels."""
    return [
        (lb.label_id, lb.track_id, lb.state, lb.class_name, lb.box.array7[0].tobytes())
        for lb in labels
    ]


class RunLabels:
    """Each frame's labels as its review file stands (the fused ones where it has none), read
    without locking or checking the review against its inputs (opening the frame does); a file
    is read again only when it changed (its size and time), so that a long drive costs a stat a
    frame. A frame whose review cannot be read holds none."""

    def __init__(self, run: RunFolder):
        self.run = run
        self._read: dict[str, tuple[tuple[int, int] | None, tuple[Label, ...]]] = {}

    def read(self, frame_ids: Sequence[str]) -> dict[str, tuple[Label, ...]]:
        labels = {}
        for frame_id in frame_ids:
            path = batch.current(review_path(self.run.root, frame_id))
            try:
                stat = path.stat()
                stamp = (stat.st_mtime_ns, stat.st_size)
            except FileNotFoundError:
                stamp = None
            known = self._read.get(frame_id)
            if known is None or known[0] != stamp:
                known = (stamp, self._labels(frame_id, path, stamp is not None))
                self._read[frame_id] = known
            labels[frame_id] = known[1]
        return labels

    def _labels(self, frame_id: str, path, reviewed: bool) -> tuple[Label, ...]:
        try:
            if reviewed:
                return read_review(path).review.labels
            return FrameReview.start(self.run.read_record(frame_id).result).labels
        except FusionReviewError:
            return ()
