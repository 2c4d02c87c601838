"""ASAM OpenLABEL 1.0 JSON of labelled frames: export, the checks the schema cannot make, import.

What an export holds (docs/formats.md, "OpenLABEL export"):

* streams ``image_2`` (camera) and ``velodyne`` (lidar), each with a coordinate system of its
  name. ``image_2``'s is KITTI's rect frame (the one P2 projects into the image), the root;
  ``velodyne``'s ``pose_wrt_parent`` is the 4×4 velo → rect transform (R0_rect · Tr_velo_to_cam).
  ``image_2``'s ``stream_properties.intrinsics_pinhole`` holds P2 and the image size. Both are
  the first frame's; a frame whose calibration differs carries its own in ``frame_properties``.
* one frame per KITTI frame, numbered by its id; ``frame_properties.streams`` names its files.
* one object per exported label (every state but rejected), ``type`` its class, with, in that
  frame's ``object_data``: the cuboid ``box3d`` and the 2D box ``box2d`` in ``image_2``, and
  element data ``label_id``, ``score``, ``truncated``, ``occluded``, ``alpha`` (num),
  ``review_state`` (text) and the fusion provenance as ``provenance.*`` (text / num / boolean /
  vec; refinement as ``provenance.refinement.*``). An object allows no other keys.

Cuboid values: ``[x, y − h/2, z, 0, rotation_y, 0, l, h, w]``: the box centre in rect (KITTI's
location is the bottom centre), Euler angles (rx, ry, rz) composed as R = Rz(rz)·Ry(ry)·Rx(rx),
and the sizes along the box's own x (length), y (height) and z (width) axes: the convention of
VCD's KITTI converter. Geometry is rounded to :data:`DECIMALS` before anything is derived from
it, and rounded so again on import, so that import → export reproduces an exported file.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any, NoReturn

import numpy as np
from jsonschema import Draft7Validator
from jsonschema.exceptions import best_match

from fusion_core.annotation.kitti_labels import complete_boxes
from fusion_core.annotation.labels import Label, ReviewState
from fusion_core.box_ranges import LABEL_ID, box_problem, class_name_problem
from fusion_core.errors import InputFileError, OpenLabelError
from fusion_core.io_utils import atomic_write_text
from fusion_core.kitti import MAX_CONDITION
from fusion_core.model import Boxes3D, Detections2D, Frame, Provenance
from fusion_core.runs.frame_record import provenance_from_dict, provenance_to_dict
from fusion_core.samples import local_sample_root

SCHEMA_VERSION = "1.0.0"
#: The OpenLABEL 1.0 JSON schema inside the sample pack.
SCHEMA_FILE = "schemas/openlabel_json_schema_v1.0.0.json"
CAMERA = "image_2"
LIDAR = "velodyne"
#: Decimals of exported and imported geometry (metres, radians): µm and µrad.
DECIMALS = 6
CUBOID = "box3d"
BBOX = "box2d"
PROVENANCE = "provenance."
#: Cuboids whose vertical axis leans further than this from the camera's y axis are not
#: upright boxes, which is all a label holds; they are skipped. KITTI's LiDAR leans about 0.6°
#: from the camera and a 10 % road grade 6°.
MAX_TILT_RAD = math.radians(10.0)
#: Element data types whose values import reads by name (the object data a label carries).
VALUE_TYPES = ("num", "text", "boolean", "vec")
#: The box fields import reads from ``num`` element data (the rest are the cuboid's).
_ELEMENT_NUMBERS = ("score", "truncated", "occluded", "alpha")


@dataclass(frozen=True, slots=True)
class FrameLabels:
    """One frame to export: the frame (calibration, image size), its labels, and the camera
    detections whose masks tell occlusion (None: each label's 2D box stands for it)."""

    frame: Frame
    labels: tuple[Label, ...]
    camera: Detections2D | None = None


@dataclass(frozen=True, slots=True)
class OpenLabelImport:
    """The labels of an OpenLABEL file: ``frames`` maps frame ids to their labels, in frame
    order; ``skipped`` says, per cuboid that could not become a label, where it is and why."""

    frames: dict[str, tuple[Label, ...]]
    skipped: tuple[str, ...]


# --- export ----------------------------------------------------------------------------------


def openlabel_document(frames: Iterable[FrameLabels]) -> dict[str, Any]:
    """The OpenLABEL document of ``frames``: at least one, with KITTI ids (digits) in increasing
    order. Each frame is done with when the next is taken: a generator keeps one frame's camera
    masks in memory at a time."""
    first: Frame | None = None
    numbers: list[int] = []
    objects: dict[str, Any] = {}
    document_frames: dict[str, Any] = {}
    for item in frames:
        number = _frame_number(item.frame.frame_id)
        if numbers and number <= numbers[-1]:
            raise ValueError(
                f"frame {item.frame.frame_id} after frame number {numbers[-1]}: an OpenLABEL "
                "export takes frames in increasing id order, each once"
            )
        numbers.append(number)
        first = first or item.frame
        frame_objects = {}
        exported = [label for label in item.labels if label.exported]
        boxes = complete_boxes(exported, item.frame, item.camera, DECIMALS)
        for index, label in enumerate(exported):
            uid = str(len(objects))
            objects[uid] = {
                "name": f"{item.frame.frame_id}/{label.label_id}",
                "type": label.class_name,
                "frame_intervals": [{"frame_start": number, "frame_end": number}],
            }
            frame_objects[uid] = {"object_data": _object_data(label, boxes[index])}
        document_frames[str(number)] = {
            "frame_properties": _frame_properties(item.frame, first),
            "objects": frame_objects,
        }
    if first is None:
        raise ValueError("an OpenLABEL export needs at least one frame")
    return {
        "openlabel": {
            "metadata": {
                "schema_version": SCHEMA_VERSION,
                "comment": "fusion-review labels of KITTI frames: cuboids and 2D boxes in "
                f"{CAMERA} (KITTI's rect camera frame)",
            },
            "streams": {
                CAMERA: {
                    "type": "camera",
                    "description": "KITTI left colour camera (image_2)",
                    "stream_properties": _camera_properties(first),
                },
                LIDAR: {"type": "lidar", "description": "KITTI Velodyne HDL-64E"},
            },
            "coordinate_systems": {
                CAMERA: {"type": "sensor_cs", "parent": "", "children": [LIDAR]},
                LIDAR: {
                    "type": "sensor_cs",
                    "parent": CAMERA,
                    "children": [],
                    "pose_wrt_parent": {"matrix4x4": _floats(first.calib.velo_to_rect)},
                },
            },
            "frame_intervals": _intervals_of(numbers),
            "frames": document_frames,
            "objects": objects,
        }
    }


def write_openlabel(
    path: str | Path, frames: Iterable[FrameLabels], schema: str | Path | None = None
) -> Path:
    """Write the OpenLABEL document of ``frames`` to ``path`` atomically, after
    :func:`check_openlabel` and, given a ``schema`` path, :func:`validate_openlabel`."""
    document = openlabel_document(frames)
    check_openlabel(document, path)
    if schema is not None:
        validate_openlabel(document, schema, path)
    return atomic_write_text(path, json.dumps(document, indent=2, allow_nan=False) + "\n")


def _frame_number(frame_id: str) -> int:
    if not frame_id.isdigit():
        raise ValueError(f"frame id {frame_id!r}: an OpenLABEL frame number needs digits")
    return int(frame_id)


def _frame_properties(frame: Frame, first: Frame) -> dict[str, Any]:
    camera: dict[str, Any] = {"uri": f"image_2/{frame.frame_id}.png"}
    properties: dict[str, Any] = {
        "streams": {CAMERA: camera, LIDAR: {"uri": f"velodyne/{frame.frame_id}.bin"}}
    }
    if _camera_properties(frame) != _camera_properties(first):
        camera["stream_properties"] = _camera_properties(frame)
    if not np.array_equal(frame.calib.velo_to_rect, first.calib.velo_to_rect):
        properties["transforms"] = {
            f"{LIDAR}_to_{CAMERA}": {
                "src": LIDAR,
                "dst": CAMERA,
                "transform_src_to_dst": {"matrix4x4": _floats(frame.calib.velo_to_rect)},
            }
        }
    return properties


def _camera_properties(frame: Frame) -> dict[str, Any]:
    height, width = frame.image_shape
    return {
        "intrinsics_pinhole": {
            "width_px": int(width),
            "height_px": int(height),
            "camera_matrix": _floats(frame.calib.P2),
        }
    }


def _object_data(label: Label, box: Boxes3D) -> dict[str, Any]:
    """The element data of one label; ``box``: its complete, rounded box (length 1)."""
    x, y, z = box.location[0]
    h, w, length = box.dimensions[0]
    cuboid = [x, y - h / 2, z, 0.0, box.rotation_y[0], 0.0, length, h, w]
    data: dict[str, list] = {
        "cuboid": [{"name": CUBOID, "coordinate_system": CAMERA, "val": _floats(cuboid)}]
    }
    if np.all(np.isfinite(box.box2d[0])):
        x1, y1, x2, y2 = box.box2d[0]
        centre_size = [(x1 + x2) / 2, (y1 + y2) / 2, x2 - x1, y2 - y1]
        data["bbox"] = [{"name": BBOX, "coordinate_system": CAMERA, "val": _floats(centre_size)}]
    values: dict[str, Any] = {
        "label_id": int(label.label_id),
        "score": float(box.score[0]),
        "truncated": float(box.truncated[0]),
        "occluded": int(box.occluded[0]),
        "alpha": float(box.alpha[0]),
        "review_state": str(label.state),
    }
    if label.provenance is not None:
        values.update(_flattened(provenance_to_dict(label.provenance), PROVENANCE))
    for name, value in values.items():
        if value is not None and not (isinstance(value, float) and not math.isfinite(value)):
            data.setdefault(_value_type(value), []).append({"name": name, "val": value})
    return data


def _flattened(data: Mapping[str, Any], prefix: str) -> Iterator[tuple[str, Any]]:
    for key, value in data.items():
        if isinstance(value, Mapping):
            yield from _flattened(value, f"{prefix}{key}.")
        else:
            yield f"{prefix}{key}", value


def _value_type(value: Any) -> str:
    if isinstance(value, bool):
        return "boolean"
    if isinstance(value, str):
        return "text"
    if isinstance(value, list | tuple):
        return "vec"
    return "num"


def _floats(values: Any) -> list[float]:
    return [float(v) for v in np.asarray(values, np.float64).reshape(-1)]


def _intervals_of(numbers: Sequence[int]) -> list[dict[str, int]]:
    """The sorted frame numbers as closed intervals of consecutive numbers."""
    intervals: list[dict[str, int]] = []
    for number in numbers:
        if intervals and intervals[-1]["frame_end"] == number - 1:
            intervals[-1]["frame_end"] = number
        else:
            intervals.append({"frame_start": number, "frame_end": number})
    return intervals


# --- validation ------------------------------------------------------------------------------


def sample_schema_path() -> Path | None:
    """The OpenLABEL 1.0 schema of the sample pack, when the pack is on this machine."""
    root = local_sample_root()
    path = None if root is None else root / SCHEMA_FILE
    return path if path is not None and path.is_file() else None


def validate_openlabel(document: Any, schema: str | Path, source: str | Path) -> None:
    """:class:`OpenLabelError` naming ``source`` and the field of the most relevant violation
    of the JSON schema in ``schema`` (draft-07), if any."""
    error = best_match(_validator(str(schema)).iter_errors(document))
    if error is not None:
        message = error.message if len(error.message) <= 200 else error.message[:200] + "..."
        field = _dotted(error.absolute_path) or "the document"
        raise OpenLabelError(source, f"{field}: {message} (OpenLABEL 1.0 schema)")


@cache
def _validator(schema: str) -> Draft7Validator:
    try:
        return Draft7Validator(json.loads(Path(schema).read_text(encoding="utf-8")))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise InputFileError(schema, f"cannot read the JSON schema ({error})") from None


def check_openlabel(document: Any, source: str | Path) -> None:
    """Raise :class:`OpenLabelError` naming ``source`` and the field for what the OpenLABEL 1.0
    schema does not check:

    * frame intervals (the top-level list, which the schema never reads, and every other):
      integer ``frame_start`` ≤ ``frame_end``; frames inside the top-level intervals, and inside
      their objects' intervals;
    * coordinate systems: parents and children declared and agreeing, no cycle;
    * transforms (``pose_wrt_parent``, frame ``transforms``): a ``matrix4x4`` of 16 finite numbers
      ending 0 0 0 1 (or quaternion / Euler forms), ``src`` and ``dst`` declared;
    * stream intrinsics and sync (which the schema's faults leave unchecked): positive integer
      image sizes, a camera matrix of 12 numbers, 5–14 distortion coefficients, integer frame
      numbers;
    * references: the streams of a frame, the objects of a frame and the coordinate systems of
      element data are declared; element data names are unique within their type in an object;
      ``object_data_pointers`` name element data the object holds.
    """
    root = _mapping(document, "the document", source).get("openlabel")
    root = _mapping(root, "openlabel", source)
    systems = _mapping(root.get("coordinate_systems", {}), "openlabel.coordinate_systems", source)
    streams = _mapping(root.get("streams", {}), "openlabel.streams", source)
    objects = _mapping(root.get("objects", {}), "openlabel.objects", source)
    frames = _mapping(root.get("frames", {}), "openlabel.frames", source)
    _check_systems(systems, source)
    for name, stream in streams.items():
        _check_stream(stream, f"openlabel.streams.{name}", source)
    scene = _intervals(root.get("frame_intervals", []), "openlabel.frame_intervals", source)
    lifetimes = {}
    held: dict[str, set[tuple[str, str]]] = {}
    for uid, obj in objects.items():
        field = f"openlabel.objects.{uid}"
        obj = _mapping(obj, field, source)
        lifetimes[uid] = _intervals(
            obj.get("frame_intervals", []), f"{field}.frame_intervals", source
        )
        held[uid] = _check_element_data(
            obj.get("object_data", {}), f"{field}.object_data", systems, source
        )
    for key, frame in frames.items():
        field = f"openlabel.frames.{key}"
        frame = _mapping(frame, field, source)
        if not key.isdigit():
            _fail(source, field, "a frame key is a frame number (digits)")
        if scene and not _inside(int(key), scene):
            _fail(source, field, "frame outside openlabel.frame_intervals")
        _check_frame_properties(frame.get("frame_properties", {}), field, systems, streams, source)
        for uid, entry in _mapping(frame.get("objects", {}), f"{field}.objects", source).items():
            where = f"{field}.objects.{uid}"
            if uid not in objects:
                _fail(source, where, "object not declared in openlabel.objects")
            if lifetimes[uid] and not _inside(int(key), lifetimes[uid]):
                _fail(source, where, f"frame outside openlabel.objects.{uid}.frame_intervals")
            data = _mapping(entry, where, source).get("object_data", {})
            held[uid] |= _check_element_data(data, f"{where}.object_data", systems, source)
    for uid, obj in objects.items():
        field = f"openlabel.objects.{uid}.object_data_pointers"
        for name, pointer in _mapping(obj.get("object_data_pointers", {}), field, source).items():
            kind = _mapping(pointer, f"{field}.{name}", source).get("type")
            if not any(n == name and kind in (None, t) for t, n in held[uid]):
                _fail(
                    source,
                    f"{field}.{name}",
                    f"points to {kind or 'element data'} {name!r}, which the object does not hold",
                )


def _check_systems(systems: Mapping[str, Any], source: str | Path) -> None:
    for name, system in systems.items():
        field = f"openlabel.coordinate_systems.{name}"
        system = _mapping(system, field, source)
        parent = system.get("parent", "")
        if parent and parent not in systems:
            _fail(source, f"{field}.parent", f"{parent!r} is not a declared coordinate system")
        for child in system.get("children", []):
            if child not in systems or systems[child].get("parent") != name:
                _fail(
                    source,
                    f"{field}.children",
                    f"{child!r} is not a declared coordinate system whose parent is {name!r}",
                )
        if "pose_wrt_parent" in system:
            if not parent:
                _fail(source, f"{field}.pose_wrt_parent", "a root coordinate system has no pose")
            _transform_matrix(system["pose_wrt_parent"], f"{field}.pose_wrt_parent", source)
        seen = {name}
        while parent:
            if parent in seen:
                _fail(source, f"{field}.parent", f"the parents of {name!r} form a cycle")
            seen.add(parent)
            parent = systems[parent].get("parent", "")


def _check_stream(stream: Any, field: str, source: str | Path) -> None:
    properties = _mapping(stream, field, source).get("stream_properties")
    if properties is None:
        return
    field = f"{field}.stream_properties"
    properties = _mapping(properties, field, source)
    for model in ("intrinsics_pinhole", "intrinsics_fisheye"):
        if model not in properties:
            continue
        intrinsics = _mapping(properties[model], f"{field}.{model}", source)
        for key in ("width_px", "height_px"):
            value = intrinsics.get(key)
            if value is not None and (not _is_int(value) or value <= 0):
                _fail(
                    source, f"{field}.{model}.{key}", f"expected a positive integer, got {value!r}"
                )
        for key, lengths in (
            ("camera_matrix", (12,)),
            ("camera_matrix_3x4", (12,)),  # VCD's name for it
            ("distortion_coeffs", tuple(range(5, 15))),
        ):
            if key in intrinsics:
                _numbers(intrinsics[key], lengths, f"{field}.{model}.{key}", source)
    sync = properties.get("sync")
    if sync is not None:
        for key, value in _mapping(sync, f"{field}.sync", source).items():
            if key in ("frame_stream", "frame_shift") and not _is_int(value):
                _fail(source, f"{field}.sync.{key}", f"expected an integer, got {value!r}")
            if key == "timestamp" and not isinstance(value, str | int | float):
                _fail(source, f"{field}.sync.{key}", f"expected a string or number, got {value!r}")


def _check_frame_properties(
    properties: Any,
    field: str,
    systems: Mapping[str, Any],
    streams: Mapping[str, Any],
    source: str | Path,
) -> None:
    field = f"{field}.frame_properties"
    properties = _mapping(properties, field, source)
    for name, stream in _mapping(properties.get("streams", {}), f"{field}.streams", source).items():
        if name not in streams:
            _fail(source, f"{field}.streams.{name}", "stream not declared in openlabel.streams")
        _check_stream(stream, f"{field}.streams.{name}", source)
    transforms = _mapping(properties.get("transforms", {}), f"{field}.transforms", source)
    for name, transform in transforms.items():
        where = f"{field}.transforms.{name}"
        transform = _mapping(transform, where, source)
        for end in ("src", "dst"):
            if transform.get(end) not in systems:
                _fail(
                    source,
                    f"{where}.{end}",
                    f"{transform.get(end)!r} is not a declared coordinate system",
                )
        _transform_matrix(
            transform.get("transform_src_to_dst"), f"{where}.transform_src_to_dst", source
        )


def _check_element_data(
    data: Any, field: str, systems: Mapping[str, Any], source: str | Path
) -> set[tuple[str, str]]:
    """The (type, name) of the element data in one ``object_data``, checked."""
    held: set[tuple[str, str]] = set()
    for kind, items in _mapping(data, field, source).items():
        if not isinstance(items, list):
            _fail(source, f"{field}.{kind}", f"expected a list, got {type(items).__name__}")
        for index, item in enumerate(items):
            where = f"{field}.{kind}.{index}"
            item = _mapping(item, where, source)
            system = item.get("coordinate_system")
            if system is not None and system not in systems:
                _fail(
                    source,
                    f"{where}.coordinate_system",
                    f"{system!r} is not a declared coordinate system",
                )
            name = item.get("name")
            if name is not None:
                if (kind, name) in held:
                    _fail(source, f"{where}.name", f"a second {kind} named {name!r} in this object")
                held.add((kind, name))
    return held


def _intervals(value: Any, field: str, source: str | Path) -> list[tuple[int, int]]:
    if not isinstance(value, list):
        _fail(source, field, f"expected a list of frame intervals, got {type(value).__name__}")
    intervals = []
    for index, interval in enumerate(value):
        where = f"{field}.{index}"
        interval = _mapping(interval, where, source)
        start, end = interval.get("frame_start"), interval.get("frame_end")
        if not (_is_int(start) and _is_int(end)) or start > end:
            _fail(
                source, where, f"expected integers frame_start ≤ frame_end, got {start!r}, {end!r}"
            )
        intervals.append((start, end))
    return intervals


def _inside(number: int, intervals: Sequence[tuple[int, int]]) -> bool:
    return any(start <= number <= end for start, end in intervals)


# --- import ----------------------------------------------------------------------------------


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
            _fail(source, f"openlabel.frames.{number}", f"a second frame of id {frame_id}")
        poses = {**static_poses, **dict(_poses_of_frame(frame, number, source))}
        to_camera = _Transforms(poses, camera)
        entries = []
        dynamic = frame.get("objects", {})
        static_here = [
            uid
            for uid, obj in objects.items()
            if uid not in dynamic
            and obj.get("object_data", {}).get("cuboid")
            and (not obj.get("frame_intervals") or _inside(number, _pairs(obj["frame_intervals"])))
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
        cx, cy, w, h = _numbers(bboxes[0].get("val"), (4,), f"{field}.bbox", source)
        box2d = np.round([cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2], DECIMALS)
    for index, cuboid in enumerate(cuboids):
        where = f"{field}.cuboid.{index}"
        system = cuboid.get("coordinate_system", obj.get("coordinate_system"))
        if cuboid.get("val") is None:
            skipped.append(f"{where}: val is null (no geometry)")
            continue
        val = _numbers(cuboid["val"], (9, 10), f"{where}.val", source)
        transform = None if system is None else to_camera(system)
        if transform is None:
            skipped.append(f"{where}: coordinate system {system!r} is not connected to {camera!r}")
            continue
        box = _rect_box(val, transform, system == camera)
        if isinstance(box, str):
            skipped.append(f"{where}: {box}")
            continue
        yield _Entry(uid, field, where, obj.get("type", ""), box, values, box2d)


def _named_values(data: Mapping[str, Any], field: str, source: str | Path) -> dict[str, Any]:
    """The values of one ``object_data`` (at ``field``)'s named num, text, boolean and vec
    entries."""
    values = {}
    for kind in VALUE_TYPES:
        for index, item in enumerate(data.get(kind, [])):
            if "name" not in item:
                continue
            if "val" not in item:
                _fail(source, f"{field}.{kind}.{index}", f"{item['name']!r} has no val")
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
        rotation = _euler_matrix(val[[5, 4, 3]], "ZYX")
        sizes = val[6:9]
    else:
        norm = np.linalg.norm(val[3:7])
        if norm == 0:
            return "quaternion of norm 0"
        rotation = _quaternion_matrix(val[3:7] / norm)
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
        _fail(source, field, f"two labels with label_id {duplicate}")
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
        if not _is_number(value):
            _fail(source, f"{entry.field}.num[{name}]", f"expected a number, got {value!r}")
        return float(value)

    occluded = number("occluded", -1)
    if not occluded.is_integer():
        _fail(source, f"{entry.field}.num[occluded]", f"expected an integer, got {occluded!r}")
    text = values.get("review_state", str(state))
    try:
        review_state = ReviewState(text)
    except ValueError:
        choices = ", ".join(s.value for s in ReviewState)
        _fail(
            source, f"{entry.field}.text[review_state]", f"expected one of {choices}, got {text!r}"
        )
    problem = class_name_problem(entry.class_name)
    if problem is not None:
        _fail(source, f"openlabel.objects.{entry.uid}.type", problem)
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
            _fail(source, f"{entry.field}.num[{field}]", problem)
        _fail(source, entry.cuboid, f"{field} (in the camera's rect frame): {problem}")
    return Label(label_id, box, review_state, _provenance(entry, source))


def _label_id(entry: _Entry, source: str | Path) -> int | None:
    value = entry.values.get("label_id")
    if value is None:
        return None
    if not _is_number(value) or not float(value).is_integer() or value not in LABEL_ID:
        _fail(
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
        _fail(source, f"{entry.field}[provenance.*]", f"not a fusion provenance ({error})")


def _camera_system(root: Mapping[str, Any], camera: str | None, source: str | Path) -> str:
    systems = root.get("coordinate_systems", {})
    if camera is not None:
        if camera not in systems:
            _fail(source, "openlabel.coordinate_systems", f"no coordinate system {camera!r}")
        return camera
    for name, stream in root.get("streams", {}).items():
        if stream.get("type") == "camera" and name in systems:
            return name
    _fail(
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
            matrix = _transform_matrix(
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
        matrix = _transform_matrix(transform["transform_src_to_dst"], field, source)
        yield (transform["src"], transform["dst"]), matrix
        yield (transform["dst"], transform["src"]), np.linalg.inv(matrix)


def _transform_matrix(data: Any, field: str, source: str | Path) -> np.ndarray:
    """(4, 4) of a transform: ``matrix4x4`` (16 numbers, row-major, ending 0 0 0 1),
    ``quaternion`` (x, y, z, w) + ``translation``, or ``euler_angles`` (+ ``sequence``, default
    ZYX) + ``translation``."""
    data = _mapping(data, field, source)
    if "matrix4x4" in data:
        matrix = _numbers(data["matrix4x4"], (16,), f"{field}.matrix4x4", source).reshape(4, 4)
        if not np.array_equal(matrix[3], [0, 0, 0, 1]):
            _fail(source, f"{field}.matrix4x4", f"last row {matrix[3].tolist()}: expected 0 0 0 1")
        if np.linalg.cond(matrix[:3, :3]) > MAX_CONDITION:
            _fail(source, f"{field}.matrix4x4", "singular: it has no inverse, so is no pose")
        return matrix
    matrix = np.eye(4)
    matrix[:3, 3] = _numbers(data.get("translation"), (3,), f"{field}.translation", source)
    if "quaternion" in data:
        quaternion = _numbers(data["quaternion"], (4,), f"{field}.quaternion", source)
        if not np.linalg.norm(quaternion):
            _fail(source, f"{field}.quaternion", "quaternion of norm 0")
        matrix[:3, :3] = _quaternion_matrix(quaternion / np.linalg.norm(quaternion))
        return matrix
    angles = _numbers(data.get("euler_angles"), (3,), f"{field}.euler_angles", source)
    sequence = data.get("sequence", "ZYX")
    if not isinstance(sequence, str) or len(sequence) != 3 or set(sequence) - set("XYZ"):
        _fail(
            source,
            f"{field}.sequence",
            f"expected three of X, Y, Z such as 'ZYX', got {sequence!r}",
        )
    matrix[:3, :3] = _euler_matrix(angles, sequence)
    return matrix


def _euler_matrix(angles: np.ndarray, sequence: str) -> np.ndarray:
    """R = R_{sequence[0]}(angles[0]) · R_{sequence[1]}(angles[1]) · R_{sequence[2]}(angles[2])."""
    rotation = np.eye(3)
    for axis, angle in zip(sequence, angles, strict=True):
        cos, sin = math.cos(angle), math.sin(angle)
        i, j = [(1, 2), (2, 0), (0, 1)]["XYZ".index(axis)]
        step = np.eye(3)
        step[i, i], step[i, j], step[j, i], step[j, j] = cos, -sin, sin, cos
        rotation = rotation @ step
    return rotation


def _quaternion_matrix(q: np.ndarray) -> np.ndarray:
    """The rotation of a unit quaternion (x, y, z, w)."""
    x, y, z, w = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


# --- small readers ---------------------------------------------------------------------------


def _fail(source: str | Path, field: str, problem: str) -> NoReturn:
    raise OpenLabelError(source, f"{field}: {problem}")


def _mapping(value: Any, field: str, source: str | Path) -> Mapping[str, Any]:
    if not isinstance(value, dict):
        _fail(source, field, f"expected a JSON object, got {type(value).__name__}")
    return value


def _numbers(value: Any, lengths: Sequence[int], field: str, source: str | Path) -> np.ndarray:
    if not isinstance(value, list) or not all(_is_number(v) for v in value):
        _fail(source, field, f"expected a list of numbers, got {value!r:.80}")
    if len(value) not in lengths:
        expected = (
            " or ".join(map(str, lengths)) if len(lengths) < 3 else f"{lengths[0]}–{lengths[-1]}"
        )
        _fail(source, field, f"expected {expected} values, got {len(value)}")
    array = np.array(value, np.float64)
    if not np.all(np.isfinite(array)):
        _fail(source, field, "values must be finite")
    return array


def _pairs(intervals: Sequence[Mapping[str, int]]) -> list[tuple[int, int]]:
    return [(interval["frame_start"], interval["frame_end"]) for interval in intervals]


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _dotted(path: Sequence[Any]) -> str:
    return ".".join(str(part) for part in path)
