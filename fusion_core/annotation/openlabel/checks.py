"""The checks of an OpenLABEL 1.0 document: :func:`check_openlabel` (what the schema cannot
make) and :func:`validate_openlabel` (the JSON schema), each failure an :class:`OpenLabelError`
naming the file and the field."""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from functools import cache
from pathlib import Path
from typing import Any

from jsonschema import Draft7Validator
from jsonschema.exceptions import best_match

from fusion_core.annotation.openlabel.format import (
    fail,
    inside,
    mapping,
    numbers,
    transform_matrix,
)
from fusion_core.errors import InputFileError, OpenLabelError
from fusion_core.samples import local_sample_root

#: The OpenLABEL 1.0 JSON schema inside the sample pack.
SCHEMA_FILE = "schemas/openlabel_json_schema_v1.0.0.json"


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
    root = mapping(document, "the document", source).get("openlabel")
    root = mapping(root, "openlabel", source)
    systems = mapping(root.get("coordinate_systems", {}), "openlabel.coordinate_systems", source)
    streams = mapping(root.get("streams", {}), "openlabel.streams", source)
    objects = mapping(root.get("objects", {}), "openlabel.objects", source)
    frames = mapping(root.get("frames", {}), "openlabel.frames", source)
    _check_systems(systems, source)
    for name, stream in streams.items():
        _check_stream(stream, f"openlabel.streams.{name}", source)
    scene = _intervals(root.get("frame_intervals", []), "openlabel.frame_intervals", source)
    lifetimes = {}
    held: dict[str, set[tuple[str, str]]] = {}
    for uid, obj in objects.items():
        field = f"openlabel.objects.{uid}"
        obj = mapping(obj, field, source)
        lifetimes[uid] = _intervals(
            obj.get("frame_intervals", []), f"{field}.frame_intervals", source
        )
        held[uid] = _check_element_data(
            obj.get("object_data", {}), f"{field}.object_data", systems, source
        )
    for key, frame in frames.items():
        field = f"openlabel.frames.{key}"
        frame = mapping(frame, field, source)
        if not key.isdigit():
            fail(source, field, "a frame key is a frame number (digits)")
        if scene and not inside(int(key), scene):
            fail(source, field, "frame outside openlabel.frame_intervals")
        _check_frame_properties(frame.get("frame_properties", {}), field, systems, streams, source)
        for uid, entry in mapping(frame.get("objects", {}), f"{field}.objects", source).items():
            where = f"{field}.objects.{uid}"
            if uid not in objects:
                fail(source, where, "object not declared in openlabel.objects")
            if lifetimes[uid] and not inside(int(key), lifetimes[uid]):
                fail(source, where, f"frame outside openlabel.objects.{uid}.frame_intervals")
            data = mapping(entry, where, source).get("object_data", {})
            held[uid] |= _check_element_data(data, f"{where}.object_data", systems, source)
    for uid, obj in objects.items():
        field = f"openlabel.objects.{uid}.object_data_pointers"
        for name, pointer in mapping(obj.get("object_data_pointers", {}), field, source).items():
            kind = mapping(pointer, f"{field}.{name}", source).get("type")
            if not any(n == name and kind in (None, t) for t, n in held[uid]):
                fail(
                    source,
                    f"{field}.{name}",
                    f"points to {kind or 'element data'} {name!r}, which the object does not hold",
                )


def _check_systems(systems: Mapping[str, Any], source: str | Path) -> None:
    for name, system in systems.items():
        field = f"openlabel.coordinate_systems.{name}"
        system = mapping(system, field, source)
        parent = system.get("parent", "")
        if parent and parent not in systems:
            fail(source, f"{field}.parent", f"{parent!r} is not a declared coordinate system")
        for child in system.get("children", []):
            if child not in systems or systems[child].get("parent") != name:
                fail(
                    source,
                    f"{field}.children",
                    f"{child!r} is not a declared coordinate system whose parent is {name!r}",
                )
        if "pose_wrt_parent" in system:
            if not parent:
                fail(source, f"{field}.pose_wrt_parent", "a root coordinate system has no pose")
            transform_matrix(system["pose_wrt_parent"], f"{field}.pose_wrt_parent", source)
        seen = {name}
        while parent:
            if parent in seen:
                fail(source, f"{field}.parent", f"the parents of {name!r} form a cycle")
            seen.add(parent)
            parent = systems[parent].get("parent", "")


def _check_stream(stream: Any, field: str, source: str | Path) -> None:
    properties = mapping(stream, field, source).get("stream_properties")
    if properties is None:
        return
    field = f"{field}.stream_properties"
    properties = mapping(properties, field, source)
    for model in ("intrinsics_pinhole", "intrinsics_fisheye"):
        if model not in properties:
            continue
        intrinsics = mapping(properties[model], f"{field}.{model}", source)
        for key in ("width_px", "height_px"):
            value = intrinsics.get(key)
            if value is not None and (not _is_int(value) or value <= 0):
                fail(
                    source, f"{field}.{model}.{key}", f"expected a positive integer, got {value!r}"
                )
        for key, lengths in (
            ("camera_matrix", (12,)),
            ("camera_matrix_3x4", (12,)),  # VCD's name for it
            ("distortion_coeffs", tuple(range(5, 15))),
        ):
            if key in intrinsics:
                numbers(intrinsics[key], lengths, f"{field}.{model}.{key}", source)
    sync = properties.get("sync")
    if sync is not None:
        for key, value in mapping(sync, f"{field}.sync", source).items():
            if key in ("frame_stream", "frame_shift") and not _is_int(value):
                fail(source, f"{field}.sync.{key}", f"expected an integer, got {value!r}")
            if key == "timestamp" and not isinstance(value, str | int | float):
                fail(source, f"{field}.sync.{key}", f"expected a string or number, got {value!r}")


def _check_frame_properties(
    properties: Any,
    field: str,
    systems: Mapping[str, Any],
    streams: Mapping[str, Any],
    source: str | Path,
) -> None:
    field = f"{field}.frame_properties"
    properties = mapping(properties, field, source)
    for name, stream in mapping(properties.get("streams", {}), f"{field}.streams", source).items():
        if name not in streams:
            fail(source, f"{field}.streams.{name}", "stream not declared in openlabel.streams")
        _check_stream(stream, f"{field}.streams.{name}", source)
    transforms = mapping(properties.get("transforms", {}), f"{field}.transforms", source)
    for name, transform in transforms.items():
        where = f"{field}.transforms.{name}"
        transform = mapping(transform, where, source)
        for end in ("src", "dst"):
            if transform.get(end) not in systems:
                fail(
                    source,
                    f"{where}.{end}",
                    f"{transform.get(end)!r} is not a declared coordinate system",
                )
        transform_matrix(
            transform.get("transform_src_to_dst"), f"{where}.transform_src_to_dst", source
        )


def _check_element_data(
    data: Any, field: str, systems: Mapping[str, Any], source: str | Path
) -> set[tuple[str, str]]:
    """The (type, name) of the element data in one ``object_data``, checked."""
    held: set[tuple[str, str]] = set()
    for kind, items in mapping(data, field, source).items():
        if not isinstance(items, list):
            fail(source, f"{field}.{kind}", f"expected a list, got {type(items).__name__}")
        for index, item in enumerate(items):
            where = f"{field}.{kind}.{index}"
            item = mapping(item, where, source)
            system = item.get("coordinate_system")
            if system is not None and system not in systems:
                fail(
                    source,
                    f"{where}.coordinate_system",
                    f"{system!r} is not a declared coordinate system",
                )
            name = item.get("name")
            if name is not None:
                if (kind, name) in held:
                    fail(source, f"{where}.name", f"a second {kind} named {name!r} in this object")
                held.add((kind, name))
    return held


def _intervals(value: Any, field: str, source: str | Path) -> list[tuple[int, int]]:
    if not isinstance(value, list):
        fail(source, field, f"expected a list of frame intervals, got {type(value).__name__}")
    intervals = []
    for index, interval in enumerate(value):
        where = f"{field}.{index}"
        interval = mapping(interval, where, source)
        start, end = interval.get("frame_start"), interval.get("frame_end")
        if not (_is_int(start) and _is_int(end)) or start > end:
            fail(
                source, where, f"expected integers frame_start ≤ frame_end, got {start!r}, {end!r}"
            )
        intervals.append((start, end))
    return intervals


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _dotted(path: Sequence[Any]) -> str:
    return ".".join(str(part) for part in path)
