"""ASAM OpenLABEL 1.0 export of labelled frames: :func:`write_openlabel`.

What an export holds (docs/formats.md, "ASAM OpenLABEL 1.0"):

* streams ``image_2`` (camera) and ``velodyne`` (lidar), each with a coordinate system of its
  name. ``image_2``'s is KITTI's rect frame (the one P2 projects into the image), the root;
  ``velodyne``'s ``pose_wrt_parent`` is the 4×4 velo → rect transform (R0_rect · Tr_velo_to_cam).
  ``image_2``'s ``stream_properties.intrinsics_pinhole`` holds P2 and the image size. Both are
  the first frame's; a frame whose calibration differs carries its own in ``frame_properties``.
* one frame per KITTI frame, numbered by its id; ``frame_properties.streams`` names its files.
* one object per track (uid its track id, ``frame_intervals`` the frames it is in: the shared
  KITTI tracking example's model), and one per exported label of no track (uids counted on
  from the largest track id); ``type`` its class, with, in each frame's ``object_data``: the
  cuboid ``box3d`` and the 2D box ``box2d`` in ``image_2``, and element data ``label_id``,
  ``track_id`` (a tracked label's), ``score``, ``truncated``, ``occluded``, ``alpha`` (num),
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
from pathlib import Path
from typing import Any

import numpy as np

from fusion_core.annotation.kitti_labels import complete_boxes
from fusion_core.annotation.labels import Label
from fusion_core.annotation.openlabel.checks import check_openlabel, validate_openlabel
from fusion_core.annotation.openlabel.format import DECIMALS, PROVENANCE
from fusion_core.io_utils import atomic_write_text
from fusion_core.model import Boxes3D, Detections2D, Frame
from fusion_core.runs.frame_record import provenance_to_dict

SCHEMA_VERSION = "1.0.0"
CAMERA = "image_2"
LIDAR = "velodyne"
CUBOID = "box3d"
BBOX = "box2d"


@dataclass(frozen=True, slots=True)
class FrameLabels:
    """One frame to export: the frame (calibration, image size), its labels, and the camera
    detections whose masks tell occlusion (None: each label's 2D box stands for it)."""

    frame: Frame
    labels: tuple[Label, ...]
    camera: Detections2D | None = None


def openlabel_document(frames: Iterable[FrameLabels]) -> dict[str, Any]:
    """The OpenLABEL document of ``frames``: at least one, with KITTI ids (digits) in increasing
    order. Each frame is done with when the next is taken: a generator keeps one frame's camera
    masks in memory at a time."""
    first: Frame | None = None
    numbers: list[int] = []
    objects: dict[str, Any] = {}
    lives: dict[str, list[int]] = {}  # each object's frame numbers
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
            uid = _object_of(label, item.frame.frame_id, number, objects, lives)
            frame_objects[uid] = {"object_data": _object_data(label, boxes[index])}
        document_frames[str(number)] = {
            "frame_properties": _frame_properties(item.frame, first),
            "objects": frame_objects,
        }
    if first is None:
        raise ValueError("an OpenLABEL export needs at least one frame")
    uids = _numbered_uids(objects)
    for uid, frames_of in lives.items():
        objects[uid]["frame_intervals"] = _intervals_of(frames_of)
    objects = {uids[uid]: obj for uid, obj in objects.items()}
    for frame in document_frames.values():
        frame["objects"] = {uids[uid]: obj for uid, obj in frame["objects"].items()}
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


def _object_of(
    label: Label, frame_id: str, number: int, objects: dict[str, Any], lives: dict[str, list[int]]
) -> str:
    """The (provisional) uid of the label's object: its track's, which lives over the track's
    frames (an object per class where a track has several), else one of its own; the object
    declared on first sight."""
    if label.track_id is None:
        uid, name = f"label {frame_id}/{label.label_id}", f"{frame_id}/{label.label_id}"
    else:
        uid = name = f"track {label.track_id}"
        if uid in objects and objects[uid]["type"] != label.class_name:  # a track of two classes
            uid = f"{uid} {label.class_name}"
    if uid not in objects:
        objects[uid] = {"name": name, "type": label.class_name}
    lives.setdefault(uid, []).append(number)
    return uid


def _numbered_uids(objects: Mapping[str, Any]) -> dict[str, str]:
    """Provisional uid → the object's uid in the file: a track's its id (its first class's
    object), the others counted on from the largest track id, in order of first sight."""
    tracks = [int(uid.split()[1]) for uid in objects if uid.startswith("track ")]
    following = max(tracks, default=-1) + 1
    uids = {}
    for uid in objects:
        if uid.startswith("track ") and len(uid.split()) == 2:
            uids[uid] = uid.split()[1]
        else:
            uids[uid], following = str(following), following + 1
    return uids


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
        "track_id": label.track_id,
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
