"""The reviewer's state, Qt-free: the frame shown, its open review session, the selection,
the dropped candidate chosen and the layers shown, each change told to the listeners of
:attr:`ReviewerModel.changed`.

The window, its panels and its commands hold none of it: they call the model and show what its
events say (the shape of napari's ``ViewerModel``). Every correction is a session operation,
applied here, so that nothing between a command and the session decides anything.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from fusion_core.annotation.labels import Label
from fusion_core.annotation.operations import Operation
from fusion_core.annotation.session import ReviewEvent, ReviewSession, Signal
from fusion_core.classes import label_classes
from fusion_core.errors import FrameLockedError, FusionReviewError, OperationError
from fusion_core.render import Layers
from fusion_core.render.style import POINT_COLOUR_MODES
from reviewer.frame_source import LoadedFrame

#: what :attr:`ReviewerModel.changed` tells: the frame shown, it completed (its lint and its
#: queue come, its labels the same), the review opened or closed or changed (``review``: the
#: session's own event), the selection, the candidate, the layers, the track selected (of a
#: sequence run), the 3D camera's following of the ego vehicle, the 3D view shown or off
FRAME, COMPLETED, REVIEW, SELECTION, CANDIDATE, LAYERS, TRACK, FOLLOW, SCENE = (
    "frame",
    "completed",
    "review",
    "selection",
    "candidate",
    "layers",
    "track",
    "follow",
    "scene",
)


@dataclass(frozen=True, slots=True)
class ModelEvent:
    """One change of the model: its ``kind`` (one of :data:`FRAME` …) and, for a change of
    the review's labels, the session's event."""

    kind: str
    review: ReviewEvent | None = None


class ReviewerModel:
    """The state of one reviewer window (see the module docstring)."""

    def __init__(self):
        self.changed = Signal()
        self.frame: LoadedFrame | None = None
        self.review: ReviewSession | None = None
        self.review_file: Path | None = None  # the frame's unusable review file, if that was it
        self.selected: int | None = None
        self.chosen: frozenset[int] = frozenset()  # labels selected together (with ``selected``)
        self.candidate: tuple[str, int] | None = None  # ("camera" | "lidar", input row)
        self.layers = Layers()
        self.track: int | None = None  # the track selected, kept through frames
        self.previous_track: int | None = None  # the one selected before (a box drawn may join)
        #: the 3D camera keeps its place relative to the ego vehicle as frames change (False:
        #: it stays where it was in the world, through the drive's ego poses)
        self.follow_ego = True
        #: the 3D view is shown (False: off, nothing built or rendered in 3D)
        self.scene_3d = True

    # -- what it holds ----------------------------------------------------------------------

    @property
    def writable(self) -> bool:
        """A review is open and this window holds its lock."""
        return self.review is not None and not self.review.read_only

    @property
    def read_only(self) -> bool:
        """A review is open that this window may only read (another session holds it, or its
        lock cannot be written: :attr:`read_only_reason`)."""
        return self.review is not None and self.review.read_only

    @property
    def read_only_reason(self) -> str | None:
        """Why this window may only read the frame's review, in words (None: it may edit it)."""
        return None if self.review is None else self.review.why_read_only

    @property
    def holder(self) -> str | None:
        """Who holds the frame when this window may only read it, in words."""
        holder = None if self.review is None else self.review.holder
        return None if holder is None else holder.describe()

    @property
    def review_state(self) -> str:
        """The open review's state as the navigator says it (``view only`` without one)."""
        return "view only" if self.review is None else str(self.review.state)

    @property
    def selected_label(self) -> Label | None:
        """The selected label of the frame shown (None: nothing, or nothing that is a label)."""
        return None if self.frame is None else self.frame.label(self.selected)

    @property
    def targets(self) -> tuple[int, ...]:
        """The labels a command for "the selection" acts on: the labels chosen together, in id
        order, else the selected one (empty: none)."""
        if len(self.chosen) > 1:
            return tuple(sorted(self.chosen))
        return () if self.selected_label is None else (self.selected,)

    @property
    def classes(self) -> tuple[str, ...]:
        """The classes a label may have: those the run fuses first, then KITTI's others."""
        if self.review is None:
            return ()
        return label_classes(self.review.inputs.config.decisions.classes)

    def undo_text(self) -> str | None:
        """What undo would undo (None: nothing it may)."""
        return self.review.undo_text if self.writable and self.review.can_undo else None

    def redo_text(self) -> str | None:
        return self.review.redo_text if self.writable and self.review.can_redo else None

    def box_of(self, label_id: int) -> np.ndarray | None:
        """(7,) rect box of a label as the review holds it now (None: no review, no label)."""
        if self.review is None or all(lab.label_id != label_id for lab in self.review.labels):
            return None
        return self.review.label(label_id).box.array7[0]

    def hand_box(self, class_name: str, x_m: float, z_m: float) -> np.ndarray:
        """(7,) a box of the class's usual size (its prior) standing on the ground at rect
        (x, z), heading forward (+z): where a box drawn by hand starts."""
        inputs = self._open_review().inputs
        prior = inputs.fusion.priors.get(class_name)
        if prior is None:
            raise OperationError(f"class {class_name!r}: no usual size to draw a box of it")
        h, w, length = prior.hwl_m
        ground_y_m = float(inputs.config.lifting.camera_height_m)
        return np.array([x_m, ground_y_m, z_m, h, w, length, -np.pi / 2])

    # -- changes ----------------------------------------------------------------------------

    def show_frame(self, frame: LoadedFrame | None, selected: int | None = None) -> None:
        """Show ``frame`` (None: none could be read) with ``selected`` selected."""
        self.frame, self.selected, self.candidate = frame, selected, None
        self.chosen = frozenset()
        self.changed.emit(ModelEvent(FRAME))

    def open_review(self, review: ReviewSession | None, review_file: Path | None = None) -> None:
        """The review of the frame shown (None: view only, ``review_file`` why, if a file)."""
        self.review, self.review_file = review, review_file
        if review is not None:
            review.changed.connect(self._review_changed)
        self.changed.emit(ModelEvent(REVIEW))

    def close_review(self) -> None:
        """Save and close the open review (its lock given back); a failure to save is raised
        after the review is let go."""
        review, self.review = self.review, None
        if review is None:
            return
        review.changed.disconnect(self._review_changed)
        self.changed.emit(ModelEvent(REVIEW))
        review.close()

    def relabelled(self, frame: LoadedFrame, selected: int | None) -> None:
        """The frame shown again with its labels as they stand (after a correction)."""
        self.frame, self.selected = frame, selected
        self.changed.emit(ModelEvent(FRAME))

    def completed(self, frame: LoadedFrame) -> None:
        """The frame shown, completed (shown before its lint and queue came): ``frame`` is it,
        its labels and views the same."""
        self.frame = frame
        self.changed.emit(ModelEvent(COMPLETED))

    def select(self, object_id: int | None) -> None:
        """Select a label (None: none); selecting the selected one tells nothing. A label
        outside the labels chosen together ends that choice."""
        if object_id not in self.chosen:
            self.chosen = frozenset()
        if object_id == self.selected:
            return
        self.selected = object_id
        if object_id is not None:
            self.candidate = None
        self.changed.emit(ModelEvent(SELECTION))

    def select_track(self, track_id: int | None) -> None:
        """Select a track of a sequence run (None: none); it stays selected from frame to
        frame, its label there selected where it has one. The track it replaces becomes the
        :attr:`previous_track`."""
        if track_id != self.track:
            if self.track is not None:
                self.previous_track = self.track
            self.track = track_id
            self.changed.emit(ModelEvent(TRACK))

    def choose(self, label_ids: frozenset[int]) -> None:
        """Select these labels together (a multi-selection; one or none: no such choice)."""
        chosen = frozenset(label_ids) if len(label_ids) > 1 else frozenset()
        if chosen != self.chosen:
            self.chosen = chosen
            self.changed.emit(ModelEvent(SELECTION))

    def apply_all(self, operations: tuple[Operation, ...], text: str) -> None:
        """Apply ``operations`` as one undo step called ``text``; when one is refused, those
        before it are undone (nothing changes) and the refusal raised."""
        review = self._writable_review()
        if not operations:
            raise OperationError(f"{text}: nothing to change")
        applied = 0
        review.begin_group(text)
        try:
            for operation in operations:
                review.apply(operation)
                applied += 1
        except FusionReviewError:
            review.end_group()
            if applied:
                review.undo()
            raise
        review.end_group()

    def choose_candidate(self, stream: str, index: int) -> None:
        """Highlight a dropped candidate: ``stream``'s input row ``index``."""
        self.candidate = (stream, index)
        self.changed.emit(ModelEvent(CANDIDATE))

    def toggle_layer(self, name: str) -> None:
        """Show or hide one of the :class:`~fusion_core.render.Layers` (e.g. ``lidar``)."""
        self.layers = replace(self.layers, **{name: not getattr(self.layers, name)})
        self.changed.emit(ModelEvent(LAYERS))

    def toggle_follow_ego(self) -> None:
        """The 3D camera follows the ego vehicle, or stays fixed in the world (the other)."""
        self.follow_ego = not self.follow_ego
        self.changed.emit(ModelEvent(FOLLOW))

    def toggle_scene_3d(self) -> None:
        """Show the 3D view, or turn it off (the other)."""
        self.scene_3d = not self.scene_3d
        self.changed.emit(ModelEvent(SCENE))

    def cycle_point_colours(self) -> None:
        """Colour the points by the next of
        :data:`~fusion_core.render.style.POINT_COLOUR_MODES` (after the last: the first)."""
        at = POINT_COLOUR_MODES.index(self.layers.point_colours)
        mode = POINT_COLOUR_MODES[(at + 1) % len(POINT_COLOUR_MODES)]
        self.layers = replace(self.layers, point_colours=mode)
        self.changed.emit(ModelEvent(LAYERS))

    def apply(self, operation: Operation) -> None:
        """Apply a correction to the open review; a
        :class:`~fusion_core.errors.FusionReviewError` when refused (nothing changes)."""
        self._writable_review().apply(operation)

    def undo(self) -> None:
        self._writable_review().undo()

    def redo(self) -> None:
        self._writable_review().redo()

    def save(self) -> None:
        self._writable_review().save()

    def begin_group(self, text: str) -> None:
        """The corrections until :meth:`end_group` are one undo step called ``text``."""
        self._writable_review().begin_group(text)

    def end_group(self) -> None:
        self._writable_review().end_group()

    def take_over(self) -> None:
        """Take the frame's lock from the session that holds it."""
        self._open_review().take_over()

    # -- internals --------------------------------------------------------------------------

    def _open_review(self) -> ReviewSession:
        if self.review is None:
            raise OperationError("this frame has no review open (see the message above)")
        return self.review

    def _writable_review(self) -> ReviewSession:
        review = self._open_review()
        if review.read_only:
            raise FrameLockedError(f"read-only: {self.read_only_reason}")
        return review

    def _review_changed(self, event: ReviewEvent) -> None:
        self.changed.emit(ModelEvent(REVIEW, event))
