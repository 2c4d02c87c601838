"""The data model: frames, 2D detections, 3D boxes, fused objects and their provenance.

Frames of reference (see docs/architecture.md):

* *velo*: the Velodyne frame, x forward, y left, z up, metres.
* *rect*: KITTI's rectified camera frame, x right, y down, z forward, metres. Every 3D box in
  this package is in it: ``location`` is the bottom centre, ``dimensions`` are (h, w, l) and
  ``rotation_y`` is the yaw about the camera y axis, radians.
* *image*: pixels of the left colour camera (image_2), u right, v down.

Values are frozen dataclasses of parallel numpy arrays (in the spirit of supervision's
``Detections``): index them with an int array or a boolean mask to filter.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, fields, replace
from enum import StrEnum
from functools import cached_property
from typing import Any

import numpy as np

# Calibration and ProjectedPoints belong to the data model but are defined below geometry (in
# calibration.py and geometry.py), which needs them: the model imports geometry, not the reverse.
from fusion_core.calibration import Calibration
from fusion_core.geometry import ProjectedPoints, project_velo_to_image

KITTI_CLASSES = ("Car", "Pedestrian", "Cyclist")


@dataclass(frozen=True, eq=False)
class Frame:
    """One KITTI frame: an id, its calibration, and lazily loaded image and scan.

    ``sequence`` names the frame's sequence (tracking ``"0001"``, odometry ``"04"``); its
    ``frame_id`` is then its index in the sequence, six digits. None for an object frame.

    ``image`` is (H, W, 3) uint8 BGR (OpenCV order); ``points_velo`` is (N, 4) float32
    (x, y, z, reflectance) in the velo frame, memory-mapped when read from a file. Both are
    loaded on first access and kept; so is :attr:`projected`, computed once per frame.
    """

    frame_id: str
    calib: Calibration
    load_image: Callable[[], np.ndarray] = field(repr=False)
    load_points: Callable[[], np.ndarray] = field(repr=False)
    load_image_shape: Callable[[], tuple[int, int]] | None = field(default=None, repr=False)
    sequence: str | None = None

    @classmethod
    def from_arrays(
        cls, frame_id: str, calib: Calibration, image: np.ndarray, points_velo: np.ndarray
    ) -> Frame:
        """A frame over arrays already in memory (tests, the GUI's edited frames)."""
        return cls(frame_id, calib, _Constant(image), _Constant(points_velo))

    @cached_property
    def image(self) -> np.ndarray:
        return self.load_image()

    @cached_property
    def points_velo(self) -> np.ndarray:
        return self.load_points()

    @cached_property
    def image_shape(self) -> tuple[int, int]:
        """(height, width) of the image in pixels; read from the file header when it can be,
        so that projecting a scan does not decode the image."""
        if self.load_image_shape is None or "image" in self.__dict__:
            return tuple(self.image.shape[:2])
        return self.load_image_shape()

    @cached_property
    def projected(self) -> ProjectedPoints:
        """The scan projected into image_2, computed once: points in front and inside the image."""
        return project_velo_to_image(self.points_velo[:, :3], self.calib, self.image_shape)


@dataclass(frozen=True, slots=True)
class _Constant:
    """A picklable zero-argument callable returning a fixed value."""

    value: Any

    def __call__(self) -> Any:
        return self.value


class _ParallelArrays:
    """Mixin for frozen dataclasses whose fields are arrays of equal first dimension."""

    __slots__ = ()

    def __len__(self) -> int:
        return len(getattr(self, fields(self)[0].name))

    def __getitem__(self, index: np.ndarray | slice | Sequence[int]):
        """Select rows with an int, an int array, a boolean mask or a slice; same type back."""
        if isinstance(index, int | np.integer):
            index = [int(index)]
        return replace(
            self,
            **{
                f.name: (None if getattr(self, f.name) is None else getattr(self, f.name)[index])
                for f in fields(self)
            },
        )


@dataclass(frozen=True, slots=True, eq=False)
class Detections2D(_ParallelArrays):
    """N instance detections in image_2.

    ``class_name``: (N,) str, a KITTI class ("Car", "Pedestrian", "Cyclist", ...).
    ``score``: (N,) float64 in [0, 1]. ``xyxy``: (N, 4) float64 box, image pixels.
    ``mask``: (N, H, W) bool full-image instance masks, or None for box-only sources.
    ``source_class``: (N,) str, the detector's own class (e.g. COCO "person"; "person+bicycle"
    for a merged cyclist).
    """

    class_name: np.ndarray
    score: np.ndarray
    xyxy: np.ndarray
    mask: np.ndarray | None = None
    source_class: np.ndarray | None = None

    def __post_init__(self):
        if self.source_class is None:
            object.__setattr__(self, "source_class", np.asarray(self.class_name).copy())

    @classmethod
    def empty(cls, image_shape: tuple[int, int] | None = None) -> Detections2D:
        mask = None if image_shape is None else np.zeros((0, *image_shape), bool)
        return cls(np.zeros(0, "<U16"), np.zeros(0), np.zeros((0, 4)), mask)


@dataclass(frozen=True, slots=True, eq=False)
class Boxes3D(_ParallelArrays):
    """N 3D boxes in the rect frame, with KITTI label_2 / result fields.

    ``class_name``: (N,) str. ``location``: (N, 3) bottom centre, rect frame, metres.
    ``dimensions``: (N, 3) (h, w, l), metres. ``rotation_y``: (N,) yaw about rect y, radians.
    ``score``: (N,) float64; 1.0 for ground truth.
    ``box2d``: (N, 4) image_2 box (x1, y1, x2, y2), pixels; NaN where unknown.
    ``truncated``: (N,) float in [0, 1]; ``occluded``: (N,) int 0..3 (-1 unknown).
    ``alpha``: (N,) observation angle, radians (NaN where unknown).
    """

    class_name: np.ndarray
    location: np.ndarray
    dimensions: np.ndarray
    rotation_y: np.ndarray
    score: np.ndarray
    box2d: np.ndarray
    truncated: np.ndarray
    occluded: np.ndarray
    alpha: np.ndarray

    @classmethod
    def create(
        cls,
        class_name: Sequence[str] | np.ndarray,
        location: np.ndarray,
        dimensions: np.ndarray,
        rotation_y: np.ndarray,
        score: np.ndarray | None = None,
        box2d: np.ndarray | None = None,
        truncated: np.ndarray | None = None,
        occluded: np.ndarray | None = None,
        alpha: np.ndarray | None = None,
    ) -> Boxes3D:
        """Boxes from the geometric fields; the label-only fields get neutral defaults."""
        n = len(class_name)

        def column(value, default, dtype=np.float64):
            return np.full(n, default, dtype) if value is None else np.asarray(value, dtype)

        return cls(
            class_name=np.asarray(class_name, dtype=str).reshape(n),
            location=np.asarray(location, np.float64).reshape(n, 3),
            dimensions=np.asarray(dimensions, np.float64).reshape(n, 3),
            rotation_y=np.asarray(rotation_y, np.float64).reshape(n),
            score=column(score, 1.0),
            box2d=np.full((n, 4), np.nan) if box2d is None else np.asarray(box2d, np.float64),
            truncated=column(truncated, 0.0),
            occluded=column(occluded, -1, np.int64),
            alpha=column(alpha, np.nan),
        )

    @classmethod
    def empty(cls) -> Boxes3D:
        return cls.create([], np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0))

    @classmethod
    def concatenate(cls, parts: Sequence[Boxes3D]) -> Boxes3D:
        if not parts:
            return cls.empty()
        return cls(
            **{f.name: np.concatenate([getattr(p, f.name) for p in parts]) for f in fields(cls)}
        )

    @property
    def center(self) -> np.ndarray:
        """(N, 3) geometric centre in the rect frame (the bottom centre raised by h/2)."""
        c = self.location.copy()
        c[:, 1] -= self.dimensions[:, 0] / 2
        return c

    @property
    def array7(self) -> np.ndarray:
        """(N, 7) ``[x, y, z, h, w, l, rotation_y]``, (x, y, z) the bottom centre, rect frame."""
        return np.column_stack([self.location, self.dimensions, self.rotation_y])


class Rule(StrEnum):
    """The fusion rule that produced a fused object."""

    MATCHED = "matched"
    RESCUED = "rescued"
    OVERRIDE_CLUSTER = "override-cluster"
    OVERRIDE_PRIOR = "override-prior"
    #: a candidate its frame dropped, kept because confident boxes of its track in neighbouring
    #: frames confirm it (the temporal pass of a sequence run, :mod:`fusion_core.tracking.temporal`)
    TRACK_CONFIRMED = "track-confirmed"


@dataclass(frozen=True, slots=True)
class Refinement:
    """What refinement did to one fused box.

    ``applied`` is False when it was skipped, with ``reason`` saying why (e.g. too few points).
    ``points_in``: points gathered in the enlarged box; ``points_kept``: after DBSCAN.
    ``yaw_change_rad``, ``center_shift_m``: how far the box moved (0 when skipped).
    """

    applied: bool
    reason: str
    points_in: int = 0
    points_kept: int = 0
    yaw_change_rad: float = 0.0
    center_shift_m: float = 0.0


@dataclass(frozen=True, slots=True)
class Provenance:
    """Why a fused object exists: the rule, its inputs and what refinement changed.

    ``camera_index`` / ``lidar_index`` index the frame's ``Detections2D`` / ``Boxes3D`` inputs
    (None where that stream had no part). ``lifted_center``: rect-frame centre (x, y, z) of the
    camera object's lifted LiDAR cluster, metres, when it had 3D support.
    ``detail``: how the rule built the box, in words (e.g. the lifted centre's correction, the
    depth cues of a pseudo-3D box). ``confirming_frames``: for :attr:`Rule.TRACK_CONFIRMED`, the
    sequence frame indices whose confident boxes of the object's track confirmed it.
    """

    rule: Rule
    fused_score: float
    camera_index: int | None = None
    camera_score: float | None = None
    camera_class: str | None = None
    lidar_index: int | None = None
    lidar_score: float | None = None
    match_distance_m: float | None = None
    lifted_points: int = 0
    lifted_center: tuple[float, float, float] | None = None
    refinement: Refinement | None = None
    detail: str = ""
    confirming_frames: tuple[int, ...] = ()


@dataclass(frozen=True, slots=True)
class FusedObject:
    """One output object: a class, a box in the rect frame, a score, and its provenance.

    ``box`` is a length-1 :class:`Boxes3D` (its ``score`` is the fused score). ``track_id``:
    the object's track in its sequence (the temporal pass of a sequence run), None for an object
    frame's or one no kept track holds.
    """

    object_id: int
    box: Boxes3D
    provenance: Provenance
    track_id: int | None = None

    @property
    def class_name(self) -> str:
        return str(self.box.class_name[0])

    @property
    def score(self) -> float:
        return float(self.box.score[0])


@dataclass(frozen=True, slots=True)
class Candidate:
    """An input that did not become a fused object, and why.

    ``stream`` is "camera" or "lidar"; ``index`` its row in that stream's input.
    """

    stream: str
    index: int
    class_name: str
    score: float
    reason: str


@dataclass(frozen=True, slots=True)
class RankedCandidate:
    """One candidate object of a frame's ranking, with its fused probability.

    ``box``: a length-1 :class:`Boxes3D` (rect) whose ``score`` is the fused probability; for a
    kept object (``object_id`` set) the decision's box. ``camera_index`` / ``lidar_index``: its
    inputs (None where that stream had no part). ``camera_view``: whether the camera could see
    its LiDAR box (None without one); ``lidar_view``: whether its camera object had LiDAR
    support (None without one).
    """

    box: Boxes3D
    object_id: int | None
    camera_index: int | None
    lidar_index: int | None
    camera_view: bool | None
    lidar_view: bool | None

    @property
    def probability(self) -> float:
        return float(self.box.score[0])


@dataclass(frozen=True, slots=True)
class FusionResult:
    """The fused objects of one frame, the candidates fusion dropped, and the ranking of every
    candidate object (kept or not) by fused probability. ``ranked`` is empty for a result not
    made by the fusion engine (a review's, an older frame record's): its decisions are then its
    ranking."""

    frame_id: str
    objects: tuple[FusedObject, ...]
    dropped: tuple[Candidate, ...]
    ranked: tuple[RankedCandidate, ...] = ()

    def boxes(self) -> Boxes3D:
        """All fused boxes as one :class:`Boxes3D`, in ``objects`` order."""
        return Boxes3D.concatenate([o.box for o in self.objects])

    def ranked_boxes(self) -> Boxes3D:
        """Every ranked candidate's box, its score the fused probability; the fused boxes where
        the result has no ranking."""
        if not self.ranked:
            return self.boxes()
        return Boxes3D.concatenate([r.box for r in self.ranked])
