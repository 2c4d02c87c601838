"""Track operations: one correction of a track, over every frame of a sequence run that holds it.

A label's track is its ``track_id`` (its fused object's, after the run's sequence pass). A track
operation is a value (its fields the arguments, ``{"op": NAME, "args": {...}}`` in a script, as
a frame's operations) that *plans* its part in each frame from the reviews as they stand
(:class:`SequenceView`): a :class:`~fusion_core.annotation.operations.TrackEdit` per frame it
touches, with concrete boxes, so that each frame's journal holds one entry for it and replays
alone. Every part carries the same ``op_id``; the frames are committed as one batch
(:func:`~fusion_core.annotation.script.apply_script`) and undone as one
(:func:`~fusion_core.annotation.script.undo_track_operation`).

Geometry that spans frames is done in the tracking frame (the rect frame of the run's first
frame, fixed to the world: :mod:`fusion_core.tracking.world`), where ego motion is removed; a
frame's position in time is its index (the sensor's 10 Hz). Boxes are ``(x, y, z, h, w, l, ry)``
in each frame's rect frame; states ``(x, y, z, θ, l, w, h)`` in the tracking frame.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from fusion_core.annotation.arguments import dataclass_from_dict
from fusion_core.annotation.inputs import ReviewInputs
from fusion_core.annotation.labels import Label
from fusion_core.annotation.operations import LabelChange, Operation, TrackEdit
from fusion_core.annotation.review import FrameReview
from fusion_core.errors import OperationError
from fusion_core.geometry import wrap_angle
from fusion_core.tracking.world import to_rect, to_tracking

#: what :func:`track_operation_from_dict` reads: operation name → class
TRACK_OPERATIONS: dict[str, type[TrackOperation]] = {}
#: fewest points gathered over a track's frames to fit its size from
FIT_MIN_POINTS = 30
#: the share of gathered points left out at each end of an extent (stray points of the ground
#: or a neighbour)
FIT_TRIM = 0.01


@dataclass(frozen=True, slots=True)
class SequenceView:
    """The reviews of a sequence run's frames as they stand, for planning a track operation.

    ``frame_ids``: increasing; ``reviews`` and ``inputs`` per frame id; ``poses``: (T, 4, 4)
    each frame's rect → the tracking frame, in ``frame_ids`` order.
    """

    frame_ids: tuple[str, ...]
    reviews: dict[str, FrameReview]
    inputs: dict[str, ReviewInputs]
    poses: np.ndarray

    def track(self, track_id: int) -> dict[str, Label]:
        """The track's labels that are exported, frame id → label, in frame order;
        :class:`OperationError` when no frame holds it."""
        labels = {}
        for frame_id in self.frame_ids:
            held = [
                lb
                for lb in self.reviews[frame_id].labels
                if lb.track_id == track_id and lb.exported
            ]
            if len(held) > 1:
                raise OperationError(f"frame {frame_id}: track {track_id} holds several labels")
            if held:
                labels[frame_id] = held[0]
        if not labels:
            raise OperationError(f"no frame holds track {track_id}")
        return labels

    def state(self, frame_id: str, box7: np.ndarray) -> np.ndarray:
        """(7,) the tracking-frame state of a rect box of frame ``frame_id``."""
        return to_tracking(box7, self.poses[self.frame_ids.index(frame_id)])[0]

    def box(self, frame_id: str, state: np.ndarray) -> np.ndarray:
        """(7,) the rect box of frame ``frame_id`` of a tracking-frame state."""
        return to_rect(np.asarray(state)[None], self.poses[self.frame_ids.index(frame_id)])[0]

    def next_track_id(self) -> int:
        """An id no label of any frame has."""
        ids = [
            lb.track_id for r in self.reviews.values() for lb in r.labels if lb.track_id is not None
        ]
        return max(ids, default=-1) + 1


class TrackOperation:
    """A correction of one track."""

    __slots__ = ()
    name: ClassVar[str]

    def plan(self, view: SequenceView, op_id: str) -> dict[str, TrackEdit]:
        """Each touched frame's part, frame id → its edit; :class:`OperationError` when it
        cannot be done (nothing changed)."""
        changes = self._changes(view)
        return {
            frame_id: TrackEdit(self.describe(), op_id, tuple(part))
            for frame_id, part in changes.items()
            if part
        }

    def _changes(self, view: SequenceView) -> dict[str, list[LabelChange]]:
        raise NotImplementedError

    def describe(self) -> str:
        raise NotImplementedError

    @property
    def corrections(self) -> int:
        """What it costs the annotator, in corrections: one (a box drawn is one more)."""
        return 1

    to_dict = Operation.to_dict


def track_operation(cls):
    """Class decorator: a frozen slotted dataclass, registered under its ``name``."""
    cls = dataclass(frozen=True, slots=True)(cls)
    TRACK_OPERATIONS[cls.name] = cls
    return cls


def track_operation_from_dict(data: dict[str, Any]) -> TrackOperation:
    """The track operation of a script entry ``{"op": NAME, "args": {...}}``."""
    cls = TRACK_OPERATIONS[data["op"]]
    unknown = sorted(set(data) - {"op", "args"})
    if unknown:
        raise OperationError(f"{data['op']}: unknown key {unknown[0]!r} (expected op, args)")
    return dataclass_from_dict(cls, data.get("args", {}), f"{cls.name}: ")


def _held(review: FrameReview, track_id: int) -> list[Label]:
    """The frame's exported labels of the track."""
    return [lb for lb in review.labels if lb.track_id == track_id and lb.exported]


def _box_change(label: Label, box7: np.ndarray) -> list[LabelChange]:
    """The change to ``box7``, none when the box stays (within float noise)."""
    if np.allclose(label.box.array7[0], box7, rtol=0, atol=1e-9):
        return []
    return [LabelChange(label.label_id, box=tuple(float(v) for v in box7))]


def _placed(view: SequenceView, track_id: int, frame_id: str, box7, class_name: str):
    """The change that puts the track's box ``box7`` in frame ``frame_id``: its label's box, or a
    new label where the frame has none of the track."""
    held = _held(view.reviews[frame_id], track_id)
    if held:
        return _box_change(held[0], box7)
    new_id = view.reviews[frame_id].next_label_id
    box = tuple(float(v) for v in box7)
    return [LabelChange(new_id, "add", class_name, box, track_id)]


@track_operation
class TrackSetClass(TrackOperation):
    """Every frame's label of the track gets ``class_name``."""

    name: ClassVar[str] = "track_set_class"
    track_id: int
    class_name: str

    def _changes(self, view):
        return {
            f: [LabelChange(lb.label_id, class_name=self.class_name)]
            for f, lb in view.track(self.track_id).items()
            if lb.class_name != self.class_name
        }

    def describe(self):
        return f"set the class of track {self.track_id} to {self.class_name}"


@track_operation
class TrackSetSize(TrackOperation):
    """Every frame's box of the track gets ``size`` (l, w, h metres; rigid objects share it),
    its bottom centre and heading kept."""

    name: ClassVar[str] = "track_set_size"
    track_id: int
    size: tuple[float, float, float]

    def _changes(self, view):
        return _sized(view, self.track_id, np.asarray(self.size, np.float64))

    def describe(self):
        length, width, height = self.size
        return (
            f"set the size of track {self.track_id} to {length:.2f} × {width:.2f} × {height:.2f} m"
        )


def _sized(view: SequenceView, track_id: int, size: np.ndarray) -> dict[str, list[LabelChange]]:
    changes = {}
    for frame_id, label in view.track(track_id).items():
        box7 = label.box.array7[0].copy()
        box7[3:6] = size[::-1]  # (h, w, l)
        changes[frame_id] = _box_change(label, box7)
    return changes


@track_operation
class TrackFitSize(TrackOperation):
    """The track's size fitted to the object's points of all its frames, gathered in the
    object's own frame (each frame's points in its box, about its bottom centre and heading):
    length and width the trimmed extents about the centre, height the trimmed top above the
    bottom."""

    name: ClassVar[str] = "track_fit_size"
    track_id: int

    def _changes(self, view):
        return _sized(view, self.track_id, fitted_size(view, self.track_id))

    def describe(self):
        return f"fit the size of track {self.track_id} to its points"


def fitted_size(view: SequenceView, track_id: int) -> np.ndarray:
    """(3,) l, w, h (metres) of the track from its points in the object's frame."""
    gathered = [
        object_points(view.inputs[f], label.box.array7[0])
        for f, label in view.track(track_id).items()
    ]
    points = np.concatenate(gathered) if gathered else np.zeros((0, 3))
    if len(points) < FIT_MIN_POINTS:
        raise OperationError(
            f"track {track_id}: {len(points)} points in its boxes, fewer than {FIT_MIN_POINTS} "
            "to fit a size from"
        )
    low, high = np.quantile(points, [FIT_TRIM, 1 - FIT_TRIM], axis=0)
    along, across = (2 * np.maximum(np.abs(low[i]), np.abs(high[i])) for i in (0, 1))
    return np.array([along, across, high[2]])


def object_points(inputs: ReviewInputs, box7: np.ndarray) -> np.ndarray:
    """(K, 3) the scan points in the rect box ``box7``, in the object's own frame: along its
    length, across it, up from its bottom centre (metres)."""
    points = inputs.points_rect[inputs.points_in_box(box7)] - box7[:3]
    cos, sin = np.cos(box7[6]), np.sin(box7[6])
    along = points[:, 0] * cos - points[:, 2] * sin
    across = points[:, 0] * sin + points[:, 2] * cos
    return np.column_stack([along, across, -points[:, 1]])


@track_operation
class TrackDelete(TrackOperation):
    """The track is a false positive from frame ``start`` to ``end`` (both included; None: its
    first or last): each of those frames' label rejected (kept, not exported). A wrong head or
    tail of a track, or all of it."""

    name: ClassVar[str] = "track_delete"
    track_id: int
    start: str | None = None
    end: str | None = None

    def _changes(self, view):
        track = view.track(self.track_id)
        low, high = _bounds(self.start, self.end)
        changes = {
            f: [LabelChange(lb.label_id, "reject")]
            for f, lb in track.items()
            if low <= int(f) <= high
        }
        if not changes:
            raise OperationError(f"track {self.track_id} has no frame {self._span()}")
        return changes

    def _span(self) -> str:
        start = "its first frame" if self.start is None else f"frame {self.start}"
        return f"from {start} to {self.end or 'its last frame'}"

    def describe(self):
        if self.start is None and self.end is None:
            return f"delete track {self.track_id}"
        return f"delete track {self.track_id} {self._span()}"


def _bounds(start: str | None, end: str | None) -> tuple[float, float]:
    """The frame indices ``start`` to ``end``, an open end unbounded."""
    return (-np.inf if start is None else int(start)), (np.inf if end is None else int(end))


@track_operation
class TrackAssign(TrackOperation):
    """Label ``label_id`` of frame ``frame_id`` (e.g. one ``add_box`` made) joins track
    ``track_id`` (None: a new track, the next free id); refused where the frame holds a label
    of that track already."""

    name: ClassVar[str] = "track_assign"
    frame_id: str
    label_id: int
    track_id: int | None = None

    def _changes(self, view):
        review = view.reviews.get(self.frame_id)
        if review is None:
            raise OperationError(f"frame {self.frame_id} is not in the run")
        label = review.label(self.label_id)
        track_id = view.next_track_id() if self.track_id is None else self.track_id
        held = [lb for lb in _held(review, track_id) if lb.label_id != self.label_id]
        if held:
            raise OperationError(
                f"frame {self.frame_id}: track {track_id} holds label {held[0].label_id}"
            )
        if label.track_id == track_id:
            return {}
        return {self.frame_id: [LabelChange(self.label_id, track_id=track_id)]}

    def describe(self):
        which = "a new track" if self.track_id is None else f"track {self.track_id}"
        return f"assign label {self.label_id} of frame {self.frame_id} to {which}"


@dataclass(frozen=True, slots=True)
class Keyframe:
    """A box drawn in one frame: ``box`` (7,) rect ``[x, y, z, h, w, l, ry]`` of ``frame_id``."""

    frame_id: str
    box: tuple[float, float, float, float, float, float, float]


@track_operation
class TrackAdd(TrackOperation):
    """The track's boxes in the frames from ``start`` to ``end`` (both included) that hold
    none of it, from its ``keyframes`` (boxes drawn) and, for a track that exists, its boxes.

    Each frame between two of those references is interpolated in the tracking frame
    (:func:`interpolated`); one beyond them is copied from the nearest, moved by the velocity
    fitted to those on that side (:func:`fitted_velocity`; ego motion compensated).
    ``track_id``: the track the boxes join (None: a new one, the next free id); ``class_name``:
    theirs (None: the track's, required for a new one). A keyframe in a frame the track holds
    sets its box there. Costs one correction a keyframe (one with none: a copy).
    """

    name: ClassVar[str] = "track_add"
    start: str
    end: str
    keyframes: tuple[Keyframe, ...] = ()
    track_id: int | None = None
    class_name: str | None = None

    def _changes(self, view):
        held = self._track(view)
        class_name = self.class_name or next((lb.class_name for lb in held.values()), None)
        if class_name is None:
            raise OperationError("track_add: class_name: required for a new track")
        low, high = _bounds(self.start, self.end)
        frames = [f for f in view.frame_ids if low <= int(f) <= high]
        drawn = {k.frame_id: np.asarray(k.box, np.float64) for k in self.keyframes}
        outside = sorted(set(drawn) - set(frames))
        if not frames:
            raise OperationError(f"track_add: the run has no frame from {self.start} to {self.end}")
        if outside:
            raise OperationError(
                f"track_add: keyframe {outside[0]} is not among the run's frames from "
                f"{self.start} to {self.end}"
            )
        references = {f: view.state(f, lb.box.array7[0]) for f, lb in held.items()}
        references |= {f: view.state(f, box) for f, box in drawn.items()}
        if not references:
            raise OperationError("track_add: a new track needs a keyframe")
        track_id = view.next_track_id() if self.track_id is None else self.track_id
        changes = {}
        for frame_id in frames:
            if frame_id in held and frame_id not in drawn:
                continue
            box7 = drawn.get(frame_id)
            if box7 is None:
                box7 = view.box(frame_id, filled(references, int(frame_id)))
            changes[frame_id] = _placed(view, track_id, frame_id, box7, class_name)
        if not any(changes.values()):
            raise OperationError(
                f"track_add: the track holds every frame from {self.start} to {self.end}"
            )
        return changes

    def _track(self, view: SequenceView) -> dict[str, Label]:
        """The track's labels, frame id → label (none for a new track)."""
        if self.track_id is None:
            return {}
        try:
            return view.track(self.track_id)
        except OperationError:  # no frame holds it: a new track of that id
            return {}

    @property
    def corrections(self) -> int:
        return max(1, len(self.keyframes))

    def describe(self):
        which = "a new track" if self.track_id is None else f"track {self.track_id}"
        count = len(self.keyframes)
        drawn = f"{count} keyframe{'s' * (count != 1)}" if count else "from its own boxes"
        return f"add {which} from frame {self.start} to {self.end} ({drawn})"


def filled(references: dict[str, np.ndarray], frame: int) -> np.ndarray:
    """(7,) the state at frame index ``frame`` from the states of other frames (frame id →
    state): interpolated between the nearest on either side, else copied from the nearest and
    moved at the velocity fitted to those on its side (:func:`fitted_velocity`)."""
    order = sorted(references, key=int)
    before = [f for f in order if int(f) < frame]
    after = [f for f in order if int(f) > frame]
    if before and after:
        a, b = before[-1], after[0]
        share = (frame - int(a)) / (int(b) - int(a))
        return interpolated(references[a], references[b], share)
    side = before[::-1] if before else after  # nearest first
    state = references[side[0]].copy()
    velocity = fitted_velocity({int(f): references[f][:3] for f in side[:VELOCITY_FRAMES]})
    state[:3] += velocity * (frame - int(side[0]))
    return state


#: frames a track's velocity is fitted over, the nearest (a second of a 10 Hz drive): enough to
#: average out the boxes' jitter, short enough for a vehicle's speed to hold
VELOCITY_FRAMES = 10
#: metres: the least noise taken on a box's centre (labels place it to a few centimetres,
#: detectors to about a decimetre), so that two boxes alone do not set a parked car moving
CENTRE_NOISE_M = 0.1


def fitted_velocity(positions: dict[int, np.ndarray]) -> np.ndarray:
    """(3,) metres per frame: the least-squares velocity of ``positions`` (frame index → (3,)
    position in the tracking frame); zero where the bird's-eye speed does not stand out of the
    centres' noise (under two standard errors: the residuals', at least
    :data:`CENTRE_NOISE_M`) or there is one position."""
    if len(positions) < 2:
        return np.zeros(3)
    frames = np.array(sorted(positions), np.float64)
    points = np.stack([positions[int(f)] for f in frames])
    dt = frames - frames.mean()
    spread = float(dt @ dt)
    velocity = dt @ (points - points.mean(axis=0)) / spread
    noise = CENTRE_NOISE_M
    if len(frames) > 2:  # the residuals' noise a bird's-eye axis, n - 2 degrees of freedom
        residuals = (points - points.mean(axis=0) - np.outer(dt, velocity))[:, [0, 2]]
        noise = max(noise, float(np.sqrt((residuals**2).sum() / (2 * (len(frames) - 2)))))
    standard_error = noise / np.sqrt(spread)
    return velocity if np.hypot(velocity[0], velocity[2]) > 2 * standard_error else np.zeros(3)


@track_operation
class TrackSplit(TrackOperation):
    """The track's labels from frame ``frame_id`` on become a new track (the next free id)."""

    name: ClassVar[str] = "track_split"
    track_id: int
    frame_id: str

    def _changes(self, view):
        track = view.track(self.track_id)
        later = [f for f in track if int(f) >= int(self.frame_id)]
        if not later or len(later) == len(track):
            raise OperationError(
                f"track {self.track_id} has no frame on either side of frame {self.frame_id}"
            )
        new_id = view.next_track_id()
        return {f: [LabelChange(track[f].label_id, track_id=new_id)] for f in later}

    def describe(self):
        return f"split track {self.track_id} at frame {self.frame_id}"


@track_operation
class TrackMerge(TrackOperation):
    """Track ``track_id``'s labels join track ``into`` (they hold no frame in common)."""

    name: ClassVar[str] = "track_merge"
    track_id: int
    into: int

    def _changes(self, view):
        track, target = view.track(self.track_id), view.track(self.into)
        common = sorted(set(track) & set(target))
        if self.track_id == self.into or common:
            where = f"both hold frame {common[0]}" if common else "the same track"
            raise OperationError(f"tracks {self.track_id} and {self.into}: {where}")
        return {f: [LabelChange(lb.label_id, track_id=self.into)] for f, lb in track.items()}

    def describe(self):
        return f"merge track {self.track_id} into track {self.into}"


def track_velocity(view: SequenceView, track: dict[str, Label], frame_id: str) -> np.ndarray:
    """(3,) the track's velocity at ``frame_id`` in the tracking frame (metres per frame),
    fitted to its boxes in the :data:`VELOCITY_FRAMES` frames nearest (:func:`fitted_velocity`;
    zero for a track of one frame)."""
    nearest = sorted(track, key=lambda f: (abs(int(f) - int(frame_id)), f))[:VELOCITY_FRAMES]
    return fitted_velocity({int(f): view.state(f, track[f].box.array7[0])[:3] for f in nearest})


@track_operation
class TrackCopy(TrackOperation):
    """The track's box of frame ``frame_id`` copied to the next (``step`` 1) or previous (−1)
    frame of the run: moved by the track's velocity, ego motion compensated."""

    name: ClassVar[str] = "track_copy"
    track_id: int
    frame_id: str
    step: int = 1

    def _changes(self, view):
        if self.step not in (1, -1):
            raise OperationError(f"track_copy: step: expected 1 or -1, got {self.step}")
        track = view.track(self.track_id)
        if self.frame_id not in track:
            raise OperationError(f"frame {self.frame_id} holds no label of track {self.track_id}")
        position = view.frame_ids.index(self.frame_id) + self.step
        if not 0 <= position < len(view.frame_ids):
            raise OperationError(f"frame {self.frame_id} has no frame {self._which()} in the run")
        target = view.frame_ids[position]
        label = track[self.frame_id]
        state = view.state(self.frame_id, label.box.array7[0])
        state[:3] += track_velocity(view, track, self.frame_id) * (int(target) - int(self.frame_id))
        box7 = view.box(target, state)
        return {target: _placed(view, self.track_id, target, box7, label.class_name)}

    def _which(self) -> str:
        return "next" if self.step == 1 else "previous"

    def describe(self):
        which = self._which()
        return f"copy track {self.track_id}'s box of frame {self.frame_id} to the {which} frame"


@track_operation
class TrackInterpolate(TrackOperation):
    """The track's boxes between keyframes ``start`` and ``end`` (both hold one), in the
    tracking frame: position at constant velocity, heading the shorter way round, size of the
    start keyframe (the track's, for a rigid object)."""

    name: ClassVar[str] = "track_interpolate"
    track_id: int
    start: str
    end: str

    def _changes(self, view):
        track = view.track(self.track_id)
        missing = [f for f in (self.start, self.end) if f not in track]
        if missing or int(self.end) <= int(self.start):
            raise OperationError(
                f"track {self.track_id}: keyframes {self.start} and {self.end}: expected two "
                "frames of the track, in order"
            )
        a = view.state(self.start, track[self.start].box.array7[0])
        b = view.state(self.end, track[self.end].box.array7[0])
        span = int(self.end) - int(self.start)
        changes = {}
        for frame_id in view.frame_ids:
            if not int(self.start) < int(frame_id) < int(self.end):
                continue
            changes[frame_id] = _placed(
                view,
                self.track_id,
                frame_id,
                view.box(frame_id, interpolated(a, b, (int(frame_id) - int(self.start)) / span)),
                track[self.start].class_name,
            )
        return changes

    def describe(self):
        return f"interpolate track {self.track_id} from frame {self.start} to {self.end}"


def interpolated(a: np.ndarray, b: np.ndarray, t: float) -> np.ndarray:
    """(7,) the state a share ``t`` of the way from state ``a`` to ``b``: position linear, the
    heading the shorter way round, the size of ``a``."""
    state = a.copy()
    state[:3] = a[:3] + t * (b[:3] - a[:3])
    state[3] = wrap_angle(a[3] + t * wrap_angle(b[3] - a[3]))
    return state


@track_operation
class TrackPropagate(TrackOperation):
    """The correction of the track's label in frame ``frame_id`` (its box and class against its
    fused object's) carried to every later frame of the track: the same offset in the object's
    own frame, the same turn of heading, the same size and class."""

    name: ClassVar[str] = "track_propagate"
    track_id: int
    frame_id: str

    def _changes(self, view):
        track = view.track(self.track_id)
        label = track.get(self.frame_id)
        fused = {o.object_id: o for o in view.inputs[self.frame_id].result.objects} if label else {}
        if label is None or label.provenance is None or label.label_id not in fused:
            raise OperationError(
                f"frame {self.frame_id}: track {self.track_id} has no fused label to propagate "
                "the correction of"
            )
        now = view.state(self.frame_id, label.box.array7[0])
        was = view.state(self.frame_id, fused[label.label_id].box.array7[0])
        offset = _rotated(now[[0, 2]] - was[[0, 2]], -was[3])
        turn, rise = wrap_angle(now[3] - was[3]), now[1] - was[1]
        changes = {}
        for frame_id, other in track.items():
            if int(frame_id) <= int(self.frame_id):
                continue
            state = view.state(frame_id, other.box.array7[0])
            state[[0, 2]] += _rotated(offset, state[3])
            state[1] += rise
            state[3] = wrap_angle(state[3] + turn)
            state[4:] = now[4:]
            part = _box_change(other, view.box(frame_id, state))
            if other.class_name != label.class_name:
                part = [
                    LabelChange(
                        other.label_id,
                        class_name=label.class_name,
                        box=(part[0].box if part else None),
                    )
                ]
            changes[frame_id] = part
        if not any(changes.values()):
            raise OperationError(
                f"track {self.track_id}: nothing to propagate after {self.frame_id}"
            )
        return changes

    def describe(self):
        return f"propagate track {self.track_id}'s correction of frame {self.frame_id} forward"


def _rotated(xz: np.ndarray, theta: float) -> np.ndarray:
    """(2,) the bird's-eye vector ``(x, z)`` turned by heading ``theta`` (rect convention: the
    length axis of heading θ is ``(cos θ, −sin θ)``)."""
    cos, sin = np.cos(theta), np.sin(theta)
    return np.array([xz[0] * cos + xz[1] * sin, -xz[0] * sin + xz[1] * cos])


def is_track_operation(data: Any) -> bool:
    """Whether a script entry names a track operation."""
    return isinstance(data, dict) and data.get("op") in TRACK_OPERATIONS
