"""The frame record (``frames/NNNNNN.json`` of a run folder) ⇄ :class:`FrameRecord`.

The record is the one source of truth of a frame's fusion: the fused boxes and the LiDAR boxes at
full precision, the provenance, the dropped candidates, the ranking of every candidate
object and (format 3) the decision inputs the frame can be decided again from
(:mod:`fusion_core.fusion.recorded`). The KITTI files ``fused/NNNNNN.txt``,
``baseline/NNNNNN.txt`` and ``ranked/NNNNNN.txt`` are exports of it, rounded as KITTI files
are. Floats stay floats, NaN becomes null, enums their values; :meth:`FrameRecord.from_dict`
restores an equal record.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np

from fusion_core.errors import InputFileError
from fusion_core.fusion.decisions import Draft
from fusion_core.fusion.recorded import DecisionInputs, LiftSummary, RefinedBox
from fusion_core.model import (
    Boxes3D,
    Candidate,
    FusedObject,
    FusionResult,
    Provenance,
    RankedCandidate,
    Refinement,
    Rule,
)

#: 2 added ``lidar``, the LiDAR boxes; 3 added ``decision_inputs``, what deciding the frame
#: again needs, and ``ranked``, every candidate object with its fused probability (absent
#: where the result has no ranking). An older record has the rest of the same layout.
FORMAT_VERSION = 3
READ_VERSIONS = (1, 2, 3)


@dataclass(frozen=True, slots=True)
class FrameRecord:
    """One frame's fusion: its result and the LiDAR boxes it fused (rect frame, as the LiDAR
    source gave them, before score calibration; ``provenance.lidar_index`` indexes them).

    ``lidar`` is None in a version-1 record, which did not keep them; ``decision_inputs``
    (what :mod:`~fusion_core.fusion.recorded` decides the frame again from) None in a record
    of version 1 or 2. ``sequence``: the frame's sequence (a tracking or odometry frame; its
    id is then its index in the sequence), written with that ``frame_index``; None for an
    object frame.
    """

    result: FusionResult
    lidar: Boxes3D | None
    decision_inputs: DecisionInputs | None = None
    sequence: str | None = None

    @property
    def frame_index(self) -> int | None:
        """The frame's index in its sequence; None for an object frame."""
        return None if self.sequence is None else int(self.result.frame_id)

    def to_dict(self) -> dict[str, Any]:
        """The record as nested dicts, lists, strings, numbers and None (``json.dumps``-ready)."""
        record = _result_to_dict(self.result)
        if self.sequence is not None:
            record["sequence"] = self.sequence
            record["frame_index"] = self.frame_index
        if self.lidar is None:
            record["format_version"] = 1  # as read: a version-1 record stays one
            record.pop("ranked", None)
            return record
        record["lidar"] = [box_to_dict(self.lidar[i]) for i in range(len(self.lidar))]
        if self.decision_inputs is None:
            record["format_version"] = 2
        else:
            record["decision_inputs"] = decision_inputs_to_dict(self.decision_inputs)
        return record

    def to_json(self) -> str:
        """The text of a ``frames/NNNNNN.json`` file."""
        return json.dumps(self.to_dict(), indent=1) + "\n"

    @classmethod
    def from_dict(cls, data: dict[str, Any], source: str = "frame record") -> FrameRecord:
        """The record of :meth:`to_dict`'s output; ``source`` names the file in errors."""
        try:
            version = data.get("format_version")
            if version not in READ_VERSIONS:
                raise ValueError(f"format_version {version!r}, expected one of {READ_VERSIONS}")
            lidar, inputs = None, None
            if version >= 2:
                lidar = Boxes3D.concatenate([box_from_dict(b) for b in data["lidar"]])
            if version >= 3:
                inputs = decision_inputs_from_dict(data["decision_inputs"])
            sequence = data.get("sequence")
            return cls(_result_from_dict(data, source), lidar, inputs, sequence)
        except (AttributeError, KeyError, TypeError, ValueError) as exc:
            raise _not_a_record(source, exc) from None


def _result_to_dict(result: FusionResult) -> dict[str, Any]:
    return {
        "format_version": FORMAT_VERSION,
        "frame_id": result.frame_id,
        "objects": [_object_to_dict(o) for o in result.objects],
        "dropped": [_plain(Candidate, c) for c in result.dropped],
    } | ({"ranked": [_ranked_to_dict(r) for r in result.ranked]} if result.ranked else {})


def _result_from_dict(data: dict[str, Any], source: str) -> FusionResult:
    try:
        objects = tuple(_object_from_dict(o) for o in data["objects"])
        dropped = tuple(Candidate(**c) for c in data["dropped"])
        ranked = tuple(_ranked_from_dict(r, objects) for r in data.get("ranked", ()))
        return FusionResult(str(data["frame_id"]), objects, dropped, ranked)
    except (AttributeError, KeyError, TypeError, ValueError) as exc:
        raise _not_a_record(source, exc) from None


def _not_a_record(source: str, exc: Exception) -> InputFileError:
    return InputFileError(source, f"not a frame record ({type(exc).__name__}: {exc})")


def _object_to_dict(obj: FusedObject) -> dict[str, Any]:
    track = {} if obj.track_id is None else {"track_id": obj.track_id}
    return {
        "object_id": obj.object_id,
        "box": box_to_dict(obj.box),
        "provenance": provenance_to_dict(obj.provenance),
    } | track


def _object_from_dict(data: dict[str, Any]) -> FusedObject:
    box = box_from_dict(data["box"])
    track_id = data.get("track_id")
    return FusedObject(
        int(data["object_id"]),
        box,
        provenance_from_dict(data["provenance"]),
        None if track_id is None else int(track_id),
    )


def _ranked_to_dict(ranked: RankedCandidate) -> dict[str, Any]:
    """A ranked candidate; a kept object's box is its object's, so only a dropped one's is
    written."""
    data = {f.name: getattr(ranked, f.name) for f in fields(RankedCandidate) if f.name != "box"}
    data["probability"] = ranked.probability
    if ranked.object_id is None:
        data["box"] = box_to_dict(ranked.box)
    return data


def _ranked_from_dict(data: dict[str, Any], objects: tuple[FusedObject, ...]) -> RankedCandidate:
    object_id = data["object_id"]
    if object_id is None:
        box = box_from_dict(data["box"])
    else:
        boxes = [o.box for o in objects if o.object_id == object_id]
        if not boxes:
            raise KeyError(f"ranked: object_id {object_id} is no object of the frame")
        box = boxes[0]
    return RankedCandidate(
        replace(box, score=np.array([float(data["probability"])])),
        object_id,
        data["camera_index"],
        data["lidar_index"],
        data["camera_view"],
        data["lidar_view"],
    )


def provenance_to_dict(provenance: Provenance) -> dict[str, Any]:
    """A :class:`Provenance` as a JSON-safe dict (``objects[].provenance`` of the record)."""
    data = _plain(Provenance, provenance)
    data["rule"] = str(provenance.rule)
    if not provenance.confirming_frames:
        data.pop("confirming_frames")  # a frame's own rule: the record stays as it was
    if provenance.refinement is not None:
        data["refinement"] = _plain(Refinement, provenance.refinement)
    return data


def provenance_from_dict(data: dict[str, Any]) -> Provenance:
    """The :class:`Provenance` of :func:`provenance_to_dict`'s output (absent keys take their
    defaults); raises KeyError, TypeError or ValueError on a malformed dict."""
    p = dict(data)
    p["rule"] = Rule(p["rule"])
    if p.get("lifted_center") is not None:
        p["lifted_center"] = tuple(float(v) for v in p["lifted_center"])
    if p.get("refinement") is not None:
        p["refinement"] = Refinement(**p["refinement"])
    p["confirming_frames"] = tuple(int(f) for f in p.get("confirming_frames", ()))
    return Provenance(**p)


def box_to_dict(box: Boxes3D) -> dict[str, Any]:
    """One box (a length-1 :class:`Boxes3D`) as a JSON-safe dict of its fields."""
    return {f.name: _json_value(getattr(box, f.name)[0]) for f in fields(Boxes3D)}


def box_from_dict(data: dict[str, Any]) -> Boxes3D:
    """The length-1 :class:`Boxes3D` of :func:`box_to_dict`'s output."""
    b = {k: _from_json(v) for k, v in data.items()}
    return Boxes3D.create(
        [b["class_name"]],
        b["location"],
        b["dimensions"],
        [b["rotation_y"]],
        score=[b["score"]],
        box2d=np.asarray(b["box2d"], np.float64).reshape(1, 4),
        truncated=[b["truncated"]],
        occluded=[b["occluded"]],
        alpha=[b["alpha"]],
    )


def decision_inputs_to_dict(inputs: DecisionInputs) -> dict[str, Any]:
    """The record's ``decision_inputs`` section (docs/formats.md)."""
    return {
        "camera": [
            {"class_name": name, "score": float(score), "xyxy": _json_value(xyxy)}
            for name, score, xyxy in zip(
                inputs.camera_class, inputs.camera_score, inputs.camera_xyxy, strict=True
            )
        ],
        "lifted": [
            {"camera_index": i, **_plain(LiftSummary, lift)} for i, lift in inputs.lifted.items()
        ],
        "overrides": [
            {"camera_index": i, **_override_to_dict(decision)}
            for i, decision in inputs.overrides.items()
        ],
        "refined": [
            {
                "box7": _json_value(r.box7),
                "refined_box7": _json_value(r.refined7),
                "refinement": _plain(Refinement, r.refinement),
            }
            for r in inputs.refined
        ],
    }


def decision_inputs_from_dict(data: dict[str, Any]) -> DecisionInputs:
    """The :class:`DecisionInputs` of :func:`decision_inputs_to_dict`'s output; raises
    KeyError, TypeError or ValueError on a malformed dict."""
    camera = data["camera"]
    lifted = {}
    for item in data["lifted"]:
        center, depth = item["center"], item["depth_range_m"]
        lifted[int(item["camera_index"])] = LiftSummary(
            None if center is None else np.array(center, np.float64),
            int(item["point_count"]),
            int(item["mask_points"]),
            None if depth is None else (float(depth[0]), float(depth[1])),
            float(item["correction_m"]),
            str(item["reason"]),
        )
    return DecisionInputs(
        tuple(str(c["class_name"]) for c in camera),
        np.array([float(c["score"]) for c in camera], np.float64),
        np.array([_from_json(c["xyxy"]) for c in camera], np.float64).reshape(-1, 4),
        lifted,
        {int(o["camera_index"]): _override_from_dict(o) for o in data["overrides"]},
        tuple(
            RefinedBox(
                _from_json(r["box7"]), _from_json(r["refined_box7"]), Refinement(**r["refinement"])
            )
            for r in data["refined"]
        ),
    )


def _override_to_dict(decision: Draft | Candidate) -> dict[str, Any]:
    if isinstance(decision, Candidate):
        return {"dropped": _plain(Candidate, decision)}
    return {
        "draft": {
            "class_name": decision.class_name,
            "score": decision.score,
            "box7": _json_value(decision.box7),
            "box2d": _json_value(decision.box2d),
            "provenance": provenance_to_dict(decision.provenance),
        }
    }


def _override_from_dict(data: dict[str, Any]) -> Draft | Candidate:
    if "dropped" in data:
        return Candidate(**data["dropped"])
    d = data["draft"]
    return Draft(
        str(d["class_name"]),
        float(d["score"]),
        _from_json(d["box7"]),
        _from_json(d["box2d"]),
        provenance_from_dict(d["provenance"]),
    )


def _plain(cls, value) -> dict[str, Any]:
    return {f.name: _json_value(getattr(value, f.name)) for f in fields(cls)}


def _json_value(value):
    """A JSON-safe copy: arrays and tuples → lists, numpy scalars → Python, NaN → None."""
    if isinstance(value, np.ndarray | list | tuple):
        return [_json_value(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _from_json(value):
    """Lists of numbers with None back to float arrays with NaN; other values unchanged."""
    if isinstance(value, list):
        return np.array([np.nan if v is None else v for v in value], np.float64)
    return np.nan if value is None else value
