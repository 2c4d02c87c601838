"""ASAM OpenLABEL 1.0 import: :func:`read_openlabel`, every cuboid of any coordinate system
connected to the camera's a label in KITTI's rect camera frame (the cuboid convention is the
export's, :mod:`fusion_core.annotation.openlabel.export`)."""

from __future__ import annotations

import json
import math
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fusion_core.annotation.labels import Label, ReviewState
from fusion_core.annotation.openlabel.checks import check_openlabel, validate_openlabel
from fusion_core.annotation.openlabel.format import (
    DECIMALS,
    PROVENANCE,
    euler_matrix,
    fail,
    inside,
    is_number,
    numbers,
    quaternion_matrix,
    transform_matrix,
)
from fusion_core.box_ranges import LABEL_ID, box_problem, class_name_problem
from fusion_core.errors import OpenLabelError
from fusion_core.model import Boxes3D, Provenance
from fusion_core.runs.frame_record import provenance_from_dict

#: Cuboids whose vertical axis leans further than this from the camera's y axis are not
#: upright boxes, which is all a label holds; they are skipped. KITTI's LiDAR leans about 0.6°
#: from the camera and a 10 % road grade 6°.
MAX_TILT_RAD = math.radians(10.0)
#: Element data types whose values import reads by name (the object data a label carries).
VALUE_TYPES = ("num", "text", "boolean", "vec")
#: The box fields import reads from ``num`` element data (the rest are the cuboid's).
_ELEMENT_NUMBERS = ("score", "truncated", "occluded", "alpha")


@dataclass(frozen=True, slots=True)
class OpenLabelImport:
    """The labels of an OpenLABEL file: ``frames`` maps frame ids to their labels, in frame
    order; ``skipped`` says, per cuboid that could not become a label, where it is and why."""

    frames: dict[str, tuple[Label, ...]]
    skipped: tuple[str, ...]


def read_openlabel(
    path: str | Path,
    camera: str | None = None,
    state: ReviewState = ReviewState.ADDED,
    schema: str | Path | None = None,
) -> OpenLabelImport:
    """The labels of an OpenLABEL 1.0 file, validated against ``schema`` when given and by
    :func:`check_openlabel` always (see :func:`labels_from_openlabel` for the rest)."""
    path = Path(path)
    try:
        document = json.loads(path.read_text(encoding="utf-8-sig"))
    except RecursionError:
        raise OpenLabelError(path, "not JSON we read: nested too deep") from None
    except FileNotFoundError:
        raise OpenLabelError(path, "no such file") from None
    except (OSError, UnicodeDecodeError) as error:
        raise OpenLabelError(path, f"cannot read the file ({error})") from None
    except json.JSONDecodeError as error:
        raise OpenLabelError(path, f"not JSON: {error.msg}", line=error.lineno) from None
    if schema is not None:
        validate_openlabel(document, schema, path)
    return labels_from_openlabel(document, path, camera, state)


def labels_from_openlabel(
    document: Any,
    source: str | Path,
    camera: str | None = None,
    state: ReviewState = ReviewState.ADDED,
) -> OpenLabelImport:
    """The labels of an OpenLABEL document, frame by frame.

    Every cuboid becomes one label (class: its object's ``type``) in the rect frame of the
    ``camera`` coordinate system (default: that of the first camera stream with a coordinate
    system of its name), from any coordinate system the file's poses and the frame's transforms
    connect to it. Dynamic (frame) object data overrides static data of the same name; an
    object's static cuboids hold in every frame of its life (all frames, without intervals). A
    file without frames is one frame, number 0. Frame ids come from the camera stream's file
    name in ``frame_properties`` (else the number, six digits). ``label_id``, ``review_state``
    (default ``state``), ``score`` (default 1), ``truncated``, ``occluded``, ``alpha``, the
    ``provenance.*`` data and the 2D box in the camera frame are read where present.
    A null cuboid, one in no coordinate system connected to the camera and a tilted one are
    listed in ``skipped``. ``source`` names the file in errors.
    """
    check_openlabel(document, source)
    root = document["openlabel"]
    systems = root.get("coordinate_systems", {})
    camera = _camera_system(root, camera, source)
    objects = root.get("objects", {})
    frames = root.get("frames", {})
    static_poses = dict(_poses_of_systems(systems, source))
    result: dict[str, tuple[Label, ...]] = {}
    skipped: list[str] = []
    for number in sorted(int(key) for key in frames) or [0]:
        frame = frames.get(str(number), {})
        frame_id = _frame_id(frame, number, camera)
        if frame_id in result:
            fail(source, f"openlabel.frames.{number}", f"a second frame of id {frame_id}")
        poses = {**static_poses, **dict(_poses_of_frame(frame, number, source))}
        to_camera = _Transforms(poses, camera)
        entries = []
        dynamic = frame.get("objects", {})
        static_here = [
            uid
            for uid, obj in objects.items()
            if uid not in dynamic
            and obj.get("object_data", {}).get("cuboid")
            and (not obj.get("frame_intervals") or inside(number, _pairs(obj["frame_intervals"])))
        ]
        for uid in [*dynamic, *static_here]:
            obj = objects[uid]
            entries.extend(
                _cuboid_entries(
                    uid, obj, dynamic.get(uid, {}), number, camera, to_camera, source, skipped
                )
            )
        result[frame_id] = _numbered_labels(entries, state, f"openlabel.frames.{number}", source)
    return OpenLabelImport(result, tuple(skipped))


@dataclass(frozen=True, slots=True)
class _Entry:
    """One cuboid of a frame on its way to a label."""

    uid: str  # its object's
    field: str  # the object_data the label's element data is read from
    cuboid: str  # the cuboid's own field
    class_name: Any  # its object's type
    array7: np.ndarray
    values: dict[str, Any]  # element data by name: num, text, boolean, vec
    box2d: np.ndarray
    track: int | None  # its object's uid, for an object that lives over several frames


def _cuboid_entries(
    uid: str,
    obj: Mapping[str, Any],
    in_frame: Mapping[str, Any],
    number: int,
    camera: str,
    to_camera: _Transforms,
    source: str | Path,
    skipped: list[str],
) -> Iterator[_Entry]:
    static = obj.get("object_data", {})
    dynamic = in_frame.get("object_data", {})
    if dynamic.get("cuboid"):
        cuboids, field = dynamic["cuboid"], f"openlabel.frames.{number}.objects.{uid}.object_data"
    else:
        cuboids, field = static.get("cuboid", []), f"openlabel.objects.{uid}.object_data"
    values = {
        **_named_values(static, f"openlabel.objects.{uid}.object_data", source),
        **_named_values(dynamic, f"openlabel.frames.{number}.objects.{uid}.object_data", source),
    }
    bboxes = [
        item
        for item in [*dynamic.get("bbox", []), *static.get("bbox", [])]
        if item.get("coordinate_system", obj.get("coordinate_system")) == camera
    ]
    box2d = np.full(4, np.nan)
    if bboxes:
        cx, cy, w, h = numbers(bboxes[0].get("val"), (4,), f"{field}.bbox", source)
        box2d = np.round([cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2], DECIMALS)
    for index, cuboid in enumerate(cuboids):
        where = f"{field}.cuboid.{index}"
        system = cuboid.get("coordinate_system", obj.get("coordinate_system"))
        if cuboid.get("val") is None:
            skipped.append(f"{where}: val is null (no geometry)")
            continue
        val = numbers(cuboid["val"], (9, 10), f"{where}.val", source)
        transform = None if system is None else to_camera(system)
        if transform is None:
            skipped.append(f"{where}: coordinate system {system!r} is not connected to {camera!r}")
            continue
        box = _rect_box(val, transform, system == camera)
        if isinstance(box, str):
            skipped.append(f"{where}: {box}")
            continue
        track = int(uid) if uid.isdigit() and _frames_spanned(obj) > 1 else None
        yield _Entry(uid, field, where, obj.get("type", ""), box, values, box2d, track)


def _frames_spanned(obj: Mapping[str, Any]) -> int:
    """How many frames the object's intervals cover (0 without intervals)."""
    return sum(end - start + 1 for start, end in _pairs(obj.get("frame_intervals", [])))


def _named_values(data: Mapping[str, Any], field: str, source: str | Path) -> dict[str, Any]:
    """The values of one ``object_data`` (at ``field``)'s named num, text, boolean and vec
    entries."""
    values = {}
    for kind in VALUE_TYPES:
        for index, item in enumerate(data.get(kind, [])):
            if "name" not in item:
                continue
            if "val" not in item:
                fail(source, f"{field}.{kind}.{index}", f"{item['name']!r} has no val")
            values[item["name"]] = item["val"]
    return values


def _rect_box(val: np.ndarray, transform: np.ndarray, in_camera: bool) -> np.ndarray | str:
    """The (7,) rect box ``[x, y, z, h, w, l, rotation_y]`` of a cuboid value, or why not.

    ``transform``: (4, 4) from the cuboid's coordinate system to the camera's. The height is the
    size along the box axis closest to the camera's y axis; the length the size along the first
    other box axis, whose direction gives rotation_y; the width the last. An upright cuboid of
    the camera frame (rx = rz = 0) keeps its ry as it is.
    """
    centre = transform[:3, :3] @ val[:3] + transform[:3, 3]
    if len(val) == 9:
        rotation = euler_matrix(val[[5, 4, 3]], "ZYX")
        sizes = val[6:9]
    else:
        norm = np.linalg.norm(val[3:7])
        if norm == 0:
            return "quaternion of norm 0"
        rotation = quaternion_matrix(val[3:7] / norm)
        sizes = val[7:10]
    axes = transform[:3, :3] @ rotation  # columns: the box's axes in the camera frame
    axes = axes / np.linalg.norm(axes, axis=0)
    vertical = int(np.argmax(np.abs(axes[1])))
    tilt = math.acos(min(1.0, abs(axes[1, vertical])))
    if tilt > MAX_TILT_RAD:
        return f"tilted {math.degrees(tilt):.1f}° from upright (a label is an upright box)"
    length_axis, width_axis = (k for k in range(3) if k != vertical)
    if in_camera and len(val) == 9 and val[3] == 0 and val[5] == 0:
        rotation_y = val[4]
    else:
        rotation_y = math.atan2(-axes[2, length_axis], axes[0, length_axis])
    height = sizes[vertical]
    box = [
        centre[0],
        centre[1] + height / 2,
        centre[2],
        height,
        sizes[width_axis],
        sizes[length_axis],
        rotation_y,
    ]
    return np.round(np.array(box, np.float64), DECIMALS)


def _numbered_labels(
    entries: Sequence[_Entry], state: ReviewState, field: str, source: str | Path
) -> tuple[Label, ...]:
    """The entries as labels: their ``label_id`` where given (unique), else counted on from the
    largest given id, in order."""
    given = [_label_id(entry, source) for entry in entries]
    taken = [i for i in given if i is not None]
    if len(set(taken)) != len(taken):
        duplicate = next(i for i in taken if taken.count(i) > 1)
        fail(source, field, f"two labels with label_id {duplicate}")
    next_id = max(taken, default=-1) + 1
    labels = []
    for entry, label_id in zip(entries, given, strict=True):
        if label_id is None:
            label_id, next_id = next_id, next_id + 1
        labels.append(_label(entry, label_id, state, source))
    return tuple(labels)


def _label(entry: _Entry, label_id: int, state: ReviewState, source: str | Path) -> Label:
    values = entry.values

    def number(name: str, default: float) -> float:
        value = values.get(name, default)
        if not is_number(value):
            fail(source, f"{entry.field}.num[{name}]", f"expected a number, got {value!r}")
        return float(value)

    occluded = number("occluded", -1)
    if not occluded.is_integer():
        fail(source, f"{entry.field}.num[occluded]", f"expected an integer, got {occluded!r}")
    text = values.get("review_state", str(state))
    try:
        review_state = ReviewState(text)
    except ValueError:
        choices = ", ".join(s.value for s in ReviewState)
        fail(
            source, f"{entry.field}.text[review_state]", f"expected one of {choices}, got {text!r}"
        )
    problem = class_name_problem(entry.class_name)
    if problem is not None:
        fail(source, f"openlabel.objects.{entry.uid}.type", problem)
    box = Boxes3D.create(
        [entry.class_name],
        entry.array7[None, :3],
        entry.array7[None, 3:6],
        entry.array7[6:7],
        score=[number("score", 1.0)],
        box2d=entry.box2d[None],
        truncated=[number("truncated", 0.0)],
        occluded=[int(occluded)],
        alpha=[number("alpha", np.nan)],
    )
    out_of_range = box_problem(box)
    if out_of_range is not None:
        field, problem = out_of_range
        if field in _ELEMENT_NUMBERS:
            fail(source, f"{entry.field}.num[{field}]", problem)
        fail(source, entry.cuboid, f"{field} (in the camera's rect frame): {problem}")
    return Label(label_id, box, review_state, _provenance(entry, source), _track_id(entry, source))


def _track_id(entry: _Entry, source: str | Path) -> int | None:
    """The label's track: its ``track_id`` element data, else its object's uid where the object
    lives over several frames (a track, as in KITTI tracking's OpenLABEL), else None."""
    value = entry.values.get("track_id", entry.track)
    if value is None:
        return None
    if not is_number(value) or not float(value).is_integer() or value < 0:
        fail(source, f"{entry.field}.num[track_id]", f"expected a track id ≥ 0, got {value!r}")
    return int(value)


def _label_id(entry: _Entry, source: str | Path) -> int | None:
    value = entry.values.get("label_id")
    if value is None:
        return None
    if not is_number(value) or not float(value).is_integer() or value not in LABEL_ID:
        fail(
            source,
            f"{entry.field}.num[label_id]",
            f"expected an integer in [0, {LABEL_ID.high:.0f}], got {value!r}",
        )
    return int(value)


def _provenance(entry: _Entry, source: str | Path) -> Provenance | None:
    flat = {k[len(PROVENANCE) :]: v for k, v in entry.values.items() if k.startswith(PROVENANCE)}
    if not flat:
        return None
    nested: dict[str, Any] = {}
    for key, value in flat.items():
        *parents, last = key.split(".")
        target = nested
        for parent in parents:
            target = target.setdefault(parent, {})
        target[last] = value
    try:
        return provenance_from_dict(nested)
    except (KeyError, TypeError, ValueError) as error:
        fail(source, f"{entry.field}[provenance.*]", f"not a fusion provenance ({error})")


def _camera_system(root: Mapping[str, Any], camera: str | None, source: str | Path) -> str:
    systems = root.get("coordinate_systems", {})
    if camera is not None:
        if camera not in systems:
            fail(source, "openlabel.coordinate_systems", f"no coordinate system {camera!r}")
        return camera
    for name, stream in root.get("streams", {}).items():
        if stream.get("type") == "camera" and name in systems:
            return name
    fail(
        source,
        "openlabel.streams",
        "no camera stream with a coordinate system of its name: name the coordinate system "
        "that is the camera frame",
    )


def _frame_id(frame: Mapping[str, Any], number: int, camera: str) -> str:
    uri = frame.get("frame_properties", {}).get("streams", {}).get(camera, {}).get("uri")
    return Path(uri).stem if uri else f"{number:06d}"


class _Transforms:
    """(4, 4) transforms from any coordinate system to ``camera`` along the given poses
    (``{(src, dst): matrix}``, both directions), found once per system."""

    def __init__(self, poses: Mapping[tuple[str, str], np.ndarray], camera: str):
        self.poses = poses
        self.camera = camera
        self.found: dict[str, np.ndarray | None] = {camera: np.eye(4)}

    def __call__(self, system: str) -> np.ndarray | None:
        if system not in self.found:
            self.found[system] = self._search(system)
        return self.found[system]

    def _search(self, start: str) -> np.ndarray | None:
        reached = {start: np.eye(4)}
        todo = [start]
        while todo:
            here = todo.pop(0)
            for (src, dst), matrix in self.poses.items():
                if src == here and dst not in reached:
                    reached[dst] = matrix @ reached[here]
                    if dst == self.camera:
                        return reached[dst]
                    todo.append(dst)
        return None


def _poses_of_systems(
    systems: Mapping[str, Any], source: str | Path
) -> Iterator[tuple[tuple[str, str], np.ndarray]]:
    """Child → parent (a ``pose_wrt_parent`` maps child coordinates into the parent's) and back."""
    for name, system in systems.items():
        if system.get("parent") and "pose_wrt_parent" in system:
            matrix = transform_matrix(
                system["pose_wrt_parent"],
                f"openlabel.coordinate_systems.{name}.pose_wrt_parent",
                source,
            )
            yield (name, system["parent"]), matrix
            yield (system["parent"], name), np.linalg.inv(matrix)


def _poses_of_frame(
    frame: Mapping[str, Any], number: int, source: str | Path
) -> Iterator[tuple[tuple[str, str], np.ndarray]]:
    transforms = frame.get("frame_properties", {}).get("transforms", {})
    for name, transform in transforms.items():
        field = f"openlabel.frames.{number}.frame_properties.transforms.{name}.transform_src_to_dst"
        matrix = transform_matrix(transform["transform_src_to_dst"], field, source)
        yield (transform["src"], transform["dst"]), matrix
        yield (transform["dst"], transform["src"]), np.linalg.inv(matrix)


def _pairs(intervals: Sequence[Mapping[str, int]]) -> list[tuple[int, int]]:
    return [(interval["frame_start"], interval["frame_end"]) for interval in intervals]
