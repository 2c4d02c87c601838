"""The corrections of a review: values that name what to do, and how it is done.

Each operation is a frozen dataclass whose fields are its arguments; ``name`` and the fields make
its journal entry (:meth:`Operation.to_dict`, read back by :func:`operation_from_dict`).
``apply(review, inputs)`` is a pure function: it returns the review after the correction, or
raises :class:`~fusion_core.errors.OperationError` saying what is wrong and changes nothing. The
history keeps the review before it, which makes undo exact.

Labels an operation makes take fusion's own rules and code (:class:`~fusion_core.fusion.
FrameFusion`): an unmatched pair's LiDAR box is rescued or dropped, its camera object overridden
or dropped, as ``fuse`` would have decided them unmatched; a match gets the combined score and
provenance of a fused pair; fit to points is fusion's refinement. Boxes are in the rect frame.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from typing import Any, ClassVar

import numpy as np

from fusion_core.annotation.arguments import dataclass_from_dict, plain
from fusion_core.annotation.inputs import ReviewInputs
from fusion_core.annotation.label_filter import LabelFilter
from fusion_core.annotation.labels import Label, ReviewState, annotated_box
from fusion_core.annotation.review import FrameReview, FrameState
from fusion_core.box_ranges import box_problem, value_problem
from fusion_core.classes import label_classes
from fusion_core.errors import OperationError
from fusion_core.fusion import unless_overlapping
from fusion_core.fusion.decisions import Draft, cluster_box
from fusion_core.fusion.fit import fit_box
from fusion_core.fusion.growth import grow_cluster
from fusion_core.fusion.matching import Match as FusionMatch
from fusion_core.geometry import wrap_angle
from fusion_core.model import Candidate, Rule

#: what :func:`operation_from_dict` reads: operation name → class
OPERATIONS: dict[str, type[Operation]] = {}


class Operation:
    """A correction of one frame's review."""

    __slots__ = ()
    name: ClassVar[str]

    def apply(self, review: FrameReview, inputs: ReviewInputs) -> FrameReview:
        """The review after this correction (the frame is then in progress)."""
        after = self._apply(review, inputs)
        return (
            after
            if after.state is FrameState.IN_PROGRESS
            else replace(after, state=FrameState.IN_PROGRESS)
        )

    def _apply(self, review: FrameReview, inputs: ReviewInputs) -> FrameReview:
        raise NotImplementedError

    def describe(self) -> str:
        """What it does, in words (the text of its undo step)."""
        raise NotImplementedError

    def to_dict(self) -> dict[str, Any]:
        """Its journal form: ``{"op": NAME, "args": {FIELD: VALUE}}``, JSON-safe."""
        return {
            "op": self.name,
            "args": {f.name: plain(getattr(self, f.name)) for f in fields(self)},
        }


def operation(cls):
    """Class decorator: a frozen slotted dataclass, registered under its ``name``."""
    cls = dataclass(frozen=True, slots=True)(cls)
    OPERATIONS[cls.name] = cls
    return cls


def operation_from_dict(data: Any) -> Operation:
    """The operation of a journal or script entry ``{"op": NAME, "args": {...}}``; an
    :class:`OperationError` saying what is wrong (unknown name, missing or extra argument, wrong
    type) otherwise."""
    if not isinstance(data, dict) or not isinstance(data.get("op"), str):
        raise OperationError('expected an object {"op": NAME, "args": {...}}')
    cls = OPERATIONS.get(data["op"])
    if cls is None:
        raise OperationError(
            f"unknown operation {data['op']!r}; expected one of {', '.join(sorted(OPERATIONS))}"
        )
    unknown = sorted(set(data) - {"op", "args"})
    if unknown:
        raise OperationError(f"{data['op']}: unknown key {unknown[0]!r} (expected op, args)")
    return dataclass_from_dict(cls, data.get("args", {}), f"{cls.name}: ")


# --- review states -------------------------------------------------------------------------

_ACCEPTABLE = (ReviewState.UNREVIEWED, ReviewState.REJECTED)
#: a box that moves less than this (metres, radians) is the same box: float noise of a refit
SAME_BOX_TOLERANCE = 1e-6


@operation
class Accept(Operation):
    """The label is right as it stands: unreviewed or rejected → accepted."""

    name: ClassVar[str] = "accept"
    label_id: int

    def _apply(self, review, inputs):
        label = review.label(self.label_id)
        if label.state not in _ACCEPTABLE:
            raise OperationError(f"label {self.label_id} is {label.state}: nothing to accept")
        return review.with_labels(replace(label, state=ReviewState.ACCEPTED))

    def describe(self):
        return f"accept label {self.label_id}"


@operation
class Reject(Operation):
    """The label is a false positive: it is kept, rejected, and not exported."""

    name: ClassVar[str] = "reject"
    label_id: int

    def _apply(self, review, inputs):
        label = review.label(self.label_id)
        if label.state is ReviewState.REJECTED:
            raise OperationError(f"label {self.label_id} is already rejected")
        return review.with_labels(replace(label, state=ReviewState.REJECTED))

    def describe(self):
        return f"reject label {self.label_id}"


@operation
class AcceptWhere(Operation):
    """Accept every unreviewed or rejected label the filter takes, as one step."""

    name: ClassVar[str] = "accept_where"
    where: LabelFilter = LabelFilter()

    def _apply(self, review, inputs):
        return _set_states(review, self.where, _ACCEPTABLE, ReviewState.ACCEPTED)

    def describe(self):
        return f"accept the labels where {self.where.describe()}"


@operation
class RejectWhere(Operation):
    """Reject every label the filter takes that is not rejected yet, as one step."""

    name: ClassVar[str] = "reject_where"
    where: LabelFilter = LabelFilter()

    def _apply(self, review, inputs):
        states = tuple(s for s in ReviewState if s is not ReviewState.REJECTED)
        return _set_states(review, self.where, states, ReviewState.REJECTED)

    def describe(self):
        return f"reject the labels where {self.where.describe()}"


def _set_states(
    review: FrameReview, where: LabelFilter, from_states: tuple, state: ReviewState
) -> FrameReview:
    chosen = [lb for lb in review.labels if lb.state in from_states and where(lb)]
    if not chosen:
        raise OperationError(f"no label to {state.removesuffix('ed')} where {where.describe()}")
    return review.with_labels(*(replace(label, state=state) for label in chosen))


@operation
class Finish(Operation):
    """Mark the frame reviewed; every label must be decided (none unreviewed)."""

    name: ClassVar[str] = "finish"

    def apply(self, review, inputs):
        if review.state is FrameState.REVIEWED:
            raise OperationError(f"frame {review.frame_id} is already reviewed")
        open_ids = [str(lb.label_id) for lb in review.labels if lb.state is ReviewState.UNREVIEWED]
        if open_ids:
            raise OperationError(
                f"frame {review.frame_id}: labels {', '.join(open_ids)} are unreviewed; accept "
                "or reject them first"
            )
        return replace(review, state=FrameState.REVIEWED)

    def describe(self):
        return "mark the frame reviewed"


# --- class and geometry --------------------------------------------------------------------


@operation
class SetClass(Operation):
    """Change a label's class (one of the classes the run fuses)."""

    name: ClassVar[str] = "set_class"
    label_id: int
    class_name: str

    def _apply(self, review, inputs):
        label = review.label(self.label_id)
        _check_class(self.class_name, inputs)
        if label.class_name == self.class_name:
            raise OperationError(f"label {self.label_id} is a {self.class_name} already")
        box = replace(label.box, class_name=np.array([self.class_name]))
        return review.with_labels(_corrected(label, box))

    def describe(self):
        return f"make label {self.label_id} a {self.class_name}"


@operation
class SetBox(Operation):
    """Move, resize or rotate a label's box: the given fields of its rect geometry replaced
    (``location`` the bottom centre, ``dimensions`` (h, w, l), metres; ``rotation_y``, radians,
    wrapped into [-π, π)). Its 2D box becomes unknown (:func:`~.labels.annotated_box`)."""

    name: ClassVar[str] = "set_box"
    label_id: int
    location: tuple[float, float, float] | None = None
    dimensions: tuple[float, float, float] | None = None
    rotation_y: float | None = None

    def __post_init__(self):
        if self.location is None and self.dimensions is None and self.rotation_y is None:
            raise OperationError("set_box: give location, dimensions or rotation_y")
        _check_geometry(self)

    def _apply(self, review, inputs):
        label = review.label(self.label_id)
        before = label.box.array7[0]
        box7 = before.copy()
        if self.location is not None:
            box7[:3] = self.location
        if self.dimensions is not None:
            box7[3:6] = self.dimensions
        if self.rotation_y is not None:
            box7[6] = wrap_angle(self.rotation_y)
        return review.with_labels(_reshaped(label, box7, before))

    def describe(self):
        what = [
            word
            for word, value in (
                ("move", self.location),
                ("resize", self.dimensions),
                ("rotate", self.rotation_y),
            )
            if value is not None
        ]
        return f"{', '.join(what) or 'reshape'} label {self.label_id}"


@operation
class FlipHeading(Operation):
    """Turn a label's heading by π (the box keeps its footprint)."""

    name: ClassVar[str] = "flip_heading"
    label_id: int

    def _apply(self, review, inputs):
        label = review.label(self.label_id)
        before = label.box.array7[0]
        box7 = before.copy()
        box7[6] = wrap_angle(box7[6] + np.pi)
        return review.with_labels(_reshaped(label, box7, before))

    def describe(self):
        return f"flip the heading of label {self.label_id}"


@operation
class FitToPoints(Operation):
    """Re-fit a label's box to the scan's points above the ground in and around it (in the
    image or not): position, size and yaw from the sides the sensor sees and the class's size
    distribution for what it does not (:func:`~fusion_core.fusion.fit.fit_box`), whether or
    not the run's config enables refinement."""

    name: ClassVar[str] = "fit_to_points"
    label_id: int

    def _apply(self, review, inputs):
        label = review.label(self.label_id)
        before = label.box.array7[0]
        prior = inputs.fusion.priors.get(label.class_name)
        if prior is None:
            raise OperationError(f"label {self.label_id}: no size prior for {label.class_name!r}")
        ground = inputs.fusion.in_view.ground  # the whole scan: the LiDAR sees past the image
        above = ground.height(inputs.points_rect) > inputs.config.lifting.ground_clearance_m
        box7, refinement = fit_box(
            before,
            inputs.points_rect[above],
            ground,
            prior,
            inputs.config.refinement,
            inputs.silhouette(None if label.provenance is None else label.provenance.camera_index),
            inputs.points_rect,
            label.class_name,
        )
        if not refinement.applied:
            raise OperationError(
                f"label {self.label_id}: fitting to the points changes nothing "
                f"({refinement.reason})"
            )
        return review.with_labels(_reshaped(label, box7, before))

    def describe(self):
        return f"fit label {self.label_id} to its points"


def _reshaped(label: Label, box7: np.ndarray, before: np.ndarray) -> Label:
    """The label with its (7,) box ``before`` reshaped to ``box7``."""
    if np.allclose(box7, before, rtol=0.0, atol=SAME_BOX_TOLERANCE):
        raise OperationError(f"label {label.label_id}: the box would not change")
    return _corrected(label, annotated_box(label.class_name, box7, float(label.box.score[0])))


def _corrected(label: Label, box) -> Label:
    """The label with an annotator's new box or class: corrected (an added label stays added)."""
    state = ReviewState.ADDED if label.state is ReviewState.ADDED else ReviewState.CORRECTED
    return replace(label, box=box, state=state)


def geometry_fields(box7: np.ndarray) -> dict[str, tuple[float, float, float] | float]:
    """A (7,) rect box ``[x, y, z, h, w, l, ry]`` as the geometry fields of :class:`SetBox` and
    :class:`AddBox`: ``location``, ``dimensions``, ``rotation_y``."""
    box7 = np.asarray(box7, np.float64)
    return {
        "location": tuple(map(float, box7[:3])),
        "dimensions": tuple(map(float, box7[3:6])),
        "rotation_y": float(box7[6]),
    }


def _check_geometry(operation: SetBox | AddBox) -> None:
    """Each given coordinate within its physical range (:mod:`fusion_core.box_ranges`)."""
    given = {
        "location": ("x", "y", "z"),
        "dimensions": ("height", "width", "length"),
        "rotation_y": ("rotation_y",),
    }
    for key, names in given.items():
        value = getattr(operation, key)
        if value is None:
            continue
        for index, (name, number) in enumerate(zip(names, np.atleast_1d(value), strict=True)):
            problem = value_problem(name, float(number))
            if problem is not None:
                where = key if key == name else f"{key}[{index}] ({name})"
                raise OperationError(f"{operation.name}: {where}: {problem}")


def _check_class(class_name: str, inputs: ReviewInputs, sized: bool = False) -> None:
    """``class_name`` is one a label may have (:func:`~fusion_core.classes.label_classes`);
    ``sized``: one with a size prior too (a box is fitted from it)."""
    classes = label_classes(inputs.config.decisions.classes)
    if class_name not in classes:
        raise OperationError(f"class {class_name!r}: expected one of {', '.join(classes)}")
    if sized and class_name not in inputs.fusion.priors:
        raise OperationError(f"class {class_name!r}: no size prior to fit a box of it")


# --- pairs of inputs -----------------------------------------------------------------------


@operation
class Unmatch(Operation):
    """Split a matched label into its camera object and its LiDAR box, each decided again by
    fusion's rules for an unmatched input: the LiDAR box rescued or dropped, the camera object
    overridden or dropped (an override box on another label is that label seen again). The
    kept halves are new, unreviewed labels with their new provenance; a dropped half is in the
    review's ``dropped`` with fusion's reason."""

    name: ClassVar[str] = "unmatch"
    label_id: int

    def _apply(self, review, inputs):
        label = review.label(self.label_id)
        provenance = label.provenance
        if provenance is None or provenance.rule is not Rule.MATCHED:
            made = "drawn by hand" if provenance is None else provenance.rule
            raise OperationError(f"label {self.label_id} is not a matched pair ({made})")
        camera, lidar = provenance.camera_index, provenance.lidar_index
        fusion = inputs.fusion
        rest = review.without(label.label_id)
        decided: list[Draft | Candidate] = [fusion.rescue(lidar, fusion.occluders(_matches(rest)))]
        override = fusion.override(camera, f"unmatched by the annotator from LiDAR box {lidar}")
        if isinstance(override, Draft):
            others = [lb for lb in rest.labels if lb.exported]
            boxes7 = [lb.box.array7[0] for lb in others]
            names = [f"{_made_by(lb)} {lb.class_name} (label {lb.label_id})" for lb in others]
            kept = [d for d in decided if isinstance(d, Draft)]
            boxes7 += [d.box7 for d in kept]
            names += [f"{d.provenance.rule} {d.class_name}" for d in kept]
            override = unless_overlapping(
                override, np.array(boxes7).reshape(-1, 7), names, inputs.config
            )
        decided.append(override)
        return _with_decisions(rest, decided, inputs, ReviewState.UNREVIEWED)

    def describe(self):
        return f"unmatch label {self.label_id}"


@operation
class Match(Operation):
    """Pair a camera object with a LiDAR box as fusion pairs them: the LiDAR geometry and
    class, the combined score, the camera's 2D box, refined; provenance ``matched`` with their
    centre distance. Labels built on either input alone give way to the new one."""

    name: ClassVar[str] = "match"
    camera_index: int
    lidar_index: int

    def _apply(self, review, inputs):
        fusion = inputs.fusion
        lifted = _lifted(self.camera_index, inputs)
        if not lifted.supported:
            raise OperationError(
                f"camera object {self.camera_index} has no 3D centre to match ({lifted.reason})"
            )
        if self.lidar_index not in set(fusion.lidar_rows.tolist()):
            raise OperationError(
                f"LiDAR box {self.lidar_index}: expected one of the {len(fusion.lidar_rows)} "
                f"boxes of a fused class ({_rows(fusion.lidar_rows)})"
            )
        users = _users(review, camera=self.camera_index) + _users(review, lidar=self.lidar_index)
        for label in users:
            if label.provenance.rule is Rule.MATCHED:
                raise OperationError(
                    f"label {label.label_id} already pairs camera object "
                    f"{label.provenance.camera_index} with LiDAR box "
                    f"{label.provenance.lidar_index}: unmatch it first"
                )
        distance = float(np.linalg.norm(lifted.center - fusion.boxes.center[self.lidar_index]))
        draft = fusion.matched(FusionMatch(self.camera_index, self.lidar_index, distance))
        rest = review.without(*(label.label_id for label in users))
        return _with_decisions(rest, [draft], inputs, ReviewState.ADDED)

    def describe(self):
        return f"match camera object {self.camera_index} with LiDAR box {self.lidar_index}"


def _matches(review: FrameReview) -> list[FusionMatch]:
    """The camera–LiDAR pairs of the review's matched labels."""
    return [
        FusionMatch(p.camera_index, p.lidar_index, p.match_distance_m)
        for p in (label.provenance for label in review.labels)
        if p is not None and p.rule is Rule.MATCHED
    ]


def _users(review: FrameReview, camera: int | None = None, lidar: int | None = None) -> list:
    """The labels built on camera object ``camera`` or on LiDAR box ``lidar``."""
    return [
        label
        for label in review.labels
        if label.provenance is not None
        and (
            (camera is not None and label.provenance.camera_index == camera)
            or (lidar is not None and label.provenance.lidar_index == lidar)
        )
    ]


def _made_by(label: Label) -> str:
    return "hand-made" if label.provenance is None else str(label.provenance.rule)


def _with_decisions(
    review: FrameReview, decided: list[Draft | Candidate], inputs: ReviewInputs, state: ReviewState
) -> FrameReview:
    """The review with fusion's decisions on some inputs: each draft finished (refined) into a
    new label in ``state``, each candidate in ``dropped`` (replacing what was there for it)."""
    decided_inputs = {
        ("camera", d.provenance.camera_index) if isinstance(d, Draft) else (d.stream, d.index)
        for d in decided
    } | {("lidar", d.provenance.lidar_index) for d in decided if isinstance(d, Draft)}
    dropped = [c for c in review.dropped if (c.stream, c.index) not in decided_inputs]
    labels = []
    for decision in decided:
        if isinstance(decision, Candidate):
            dropped.append(decision)
            continue
        fused = inputs.fusion.finish(review.next_label_id + len(labels), decision)
        labels.append(Label(fused.object_id, fused.box, state, fused.provenance))
    return replace(review.with_labels(*labels), dropped=tuple(dropped))


def _lifted(camera_index: int, inputs: ReviewInputs):
    lifted = inputs.fusion.lifted.get(camera_index)
    if lifted is None:
        rows = inputs.fusion.camera_rows
        raise OperationError(
            f"camera object {camera_index}: expected one of the {len(rows)} detections of a "
            f"fused class ({_rows(rows)})"
        )
    return lifted


def _rows(rows: np.ndarray) -> str:
    return ", ".join(str(int(i)) for i in rows) or "none"


# --- labels added and removed --------------------------------------------------------------


@operation
class AddFromCamera(Operation):
    """Add the box fusion's override makes of a camera object (its lifted cluster grown in
    the scan, or a pseudo-3D box from the class size prior without 3D support), whatever its
    score; provenance ``override-cluster`` / ``override-prior``."""

    name: ClassVar[str] = "add_from_camera"
    camera_index: int

    def _apply(self, review, inputs):
        _lifted(self.camera_index, inputs)
        users = _users(review, camera=self.camera_index)
        if users:
            raise OperationError(
                f"camera object {self.camera_index} is label {users[0].label_id} already"
            )
        decision = inputs.fusion.override(self.camera_index, "added by the annotator", True)
        if isinstance(decision, Candidate):
            raise OperationError(
                f"camera object {self.camera_index} gives no box: {decision.reason}"
            )
        return _with_decisions(review, [decision], inputs, ReviewState.ADDED)

    def describe(self):
        return f"add the box of camera object {self.camera_index}"


@operation
class AddFromPoints(Operation):
    """Add a box of class ``class_name`` fitted to chosen scan points (rows of the frame's
    ``points_velo``) as override fits a cluster: the class size prior, PCA yaw when the points
    are elongated enough, standing on the ground."""

    name: ClassVar[str] = "add_from_points"
    class_name: str
    point_indices: tuple[int, ...]

    def _apply(self, review, inputs):
        _check_class(self.class_name, inputs, sized=True)
        count = len(inputs.points_rect)
        rows = self.point_indices
        if not rows or min(rows) < 0 or max(rows) >= count:
            raise OperationError(
                f"point_indices: expected rows of the scan, 0..{count - 1}, at least one"
            )
        rows = np.array(rows, np.int64)
        return _add_cluster(review, self.class_name, inputs.points_rect[np.unique(rows)], inputs)

    def describe(self):
        return f"add a {self.class_name} fitted to {len(self.point_indices)} points"


@operation
class AddFromSeed(Operation):
    """Add a box of class ``class_name`` fitted to the cluster grown from one scan point (row
    ``seed_index`` of ``points_velo``), grown as override grows a camera object's cluster."""

    name: ClassVar[str] = "add_from_seed"
    class_name: str
    seed_index: int

    def _apply(self, review, inputs):
        _check_class(self.class_name, inputs, sized=True)
        count = len(inputs.points_rect)
        if not 0 <= self.seed_index < count:
            raise OperationError(f"seed_index: expected a row of the scan, 0..{count - 1}")
        fusion, lifting = inputs.fusion, inputs.config.lifting
        grown = grow_cluster(
            inputs.points_rect[[self.seed_index]],
            fusion.scan,
            fusion.priors[self.class_name],
            lifting.cluster_eps_m,
            lifting.cluster_min_samples,
        )
        if not grown.added:
            raise OperationError(
                f"point {self.seed_index}: no cluster grows from it ({grown.note})"
            )
        return _add_cluster(review, self.class_name, grown.points_rect, inputs)

    def describe(self):
        return f"add a {self.class_name} grown from point {self.seed_index}"


def _add_cluster(
    review: FrameReview, class_name: str, points_rect: np.ndarray, inputs: ReviewInputs
) -> FrameReview:
    """The review with a hand-made label of ``class_name`` fitted to (K, 3) rect points."""
    fusion = inputs.fusion
    box7, _ = cluster_box(points_rect, fusion.priors[class_name], fusion.in_view, inputs.config)
    box = annotated_box(class_name, box7, 1.0)
    return review.with_labels(Label(review.next_label_id, box, ReviewState.ADDED, None))


@operation
class AddBox(Operation):
    """Add a box drawn by hand: rect bottom centre ``location``, ``dimensions`` (h, w, l),
    metres, ``rotation_y``, radians; score 1."""

    name: ClassVar[str] = "add_box"
    class_name: str
    location: tuple[float, float, float]
    dimensions: tuple[float, float, float]
    rotation_y: float

    def __post_init__(self):
        _check_geometry(self)

    @property
    def box7(self) -> np.ndarray:
        """(7,) the rect box drawn, ``[x, y, z, h, w, l, ry]`` (``ry`` wrapped into [-π, π))."""
        return np.array([*self.location, *self.dimensions, wrap_angle(self.rotation_y)])

    def _apply(self, review, inputs):
        _check_class(self.class_name, inputs)
        box = annotated_box(self.class_name, self.box7, 1.0)
        return review.with_labels(Label(review.next_label_id, box, ReviewState.ADDED, None))

    def describe(self):
        return f"add a {self.class_name} box"


@operation
class Delete(Operation):
    """Remove a label from the review (a false positive is better rejected: it stays visible)."""

    name: ClassVar[str] = "delete"
    label_id: int

    def _apply(self, review, inputs):
        return review.without(review.label(self.label_id).label_id)

    def describe(self):
        return f"delete label {self.label_id}"


# --- a track operation's part in one frame ---------------------------------------------------


@dataclass(frozen=True, slots=True)
class LabelChange:
    """One label's part in a track operation: ``kind`` ``change`` (the label's class, box or
    track, each None where it stays), ``add`` (a new label: ``label_id`` is the id it takes,
    the frame's next; class and box required) or ``reject``. ``box``: (7,) rect
    ``[x, y, z, h, w, l, ry]``."""

    label_id: int
    kind: str = "change"
    class_name: str | None = None
    box: tuple[float, float, float, float, float, float, float] | None = None
    track_id: int | None = None


@operation
class TrackEdit(Operation):
    """A track operation's part in this frame (:mod:`~fusion_core.annotation.tracks`): the
    changes it planned, with concrete boxes, so that the frame's journal replays alone.
    ``text``: the track operation in words; ``op_id``: the same in every frame it touched (what
    undoes it as one)."""

    name: ClassVar[str] = "track_edit"
    text: str
    op_id: str
    changes: tuple[LabelChange, ...]

    def _apply(self, review, inputs):
        if not self.changes:
            raise OperationError(f"{self.text}: nothing to change in frame {review.frame_id}")
        for change in self.changes:
            review = _changed(review, change, inputs)
        return review

    def describe(self):
        return f"{self.text} [{self.op_id}]"


def _changed(review: FrameReview, change: LabelChange, inputs: ReviewInputs) -> FrameReview:
    if change.kind == "reject":
        label = review.label(change.label_id)
        if label.state is ReviewState.REJECTED:
            return review
        return review.with_labels(replace(label, state=ReviewState.REJECTED))
    if change.kind not in ("change", "add"):
        raise OperationError(
            f"label {change.label_id}: kind {change.kind!r}: expected change, add or reject"
        )
    if change.class_name is not None:
        _check_class(change.class_name, inputs)
    if change.kind == "add":
        if change.label_id < review.next_label_id or change.class_name is None or not change.box:
            raise OperationError(
                f"label {change.label_id}: an added label needs a new id, a class and a box"
            )
        box = _checked_box(change.label_id, change.class_name, change.box, 1.0)
        label = Label(change.label_id, box, ReviewState.ADDED, None, change.track_id)
        return review.with_labels(label)
    label = review.label(change.label_id)
    if change.class_name is not None or change.box is not None:
        box7 = label.box.array7[0] if change.box is None else change.box
        class_name = change.class_name or label.class_name
        box = _checked_box(label.label_id, class_name, box7, float(label.box.score[0]))
        label = _corrected(label, box)
    if change.track_id is not None:
        label = replace(label, track_id=change.track_id)
    return review.with_labels(label)


def _checked_box(label_id: int, class_name: str, box7, score: float):
    """The annotated box, each field within its physical range."""
    box = annotated_box(class_name, np.asarray(box7, np.float64), score)
    problem = box_problem(box)
    if problem is not None:
        raise OperationError(f"label {label_id}: box {problem[0]}: {problem[1]}")
    return box
