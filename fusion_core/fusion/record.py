"""FusionResult ⇄ JSON-safe dicts (``DIR/frames/NNNNNN.json`` of ``fusion-review run``).

Floats stay floats, NaN becomes null, enums their values; :func:`result_from_dict` restores
an equal :class:`~fusion_core.model.FusionResult`.
"""

from __future__ import annotations

import math
from dataclasses import fields
from typing import Any

import numpy as np

from fusion_core.errors import InputFileError
from fusion_core.model import (
    Boxes3D,
    Candidate,
    FusedObject,
    FusionResult,
    Provenance,
    Refinement,
    Rule,
)

FORMAT_VERSION = 1


def result_to_dict(result: FusionResult) -> dict[str, Any]:
    """The result as nested dicts, lists, strings, numbers and None (``json.dumps``-ready)."""
    return {
        "format_version": FORMAT_VERSION,
        "frame_id": result.frame_id,
        "objects": [_object_to_dict(o) for o in result.objects],
        "dropped": [_plain(Candidate, c) for c in result.dropped],
    }


def result_from_dict(data: dict[str, Any], source: str = "fusion record") -> FusionResult:
    """The :class:`FusionResult` of :func:`result_to_dict`'s output; ``source`` names the file in
    errors."""
    try:
        objects = tuple(_object_from_dict(o) for o in data["objects"])
        dropped = tuple(Candidate(**c) for c in data["dropped"])
        return FusionResult(str(data["frame_id"]), objects, dropped)
    except (AttributeError, KeyError, TypeError, ValueError) as exc:
        raise InputFileError(source, f"not a fusion record ({type(exc).__name__}: {exc})") from None


def _object_to_dict(obj: FusedObject) -> dict[str, Any]:
    return {
        "object_id": obj.object_id,
        "box": box_to_dict(obj.box),
        "provenance": provenance_to_dict(obj.provenance),
    }


def _object_from_dict(data: dict[str, Any]) -> FusedObject:
    return FusedObject(
        int(data["object_id"]), box_from_dict(data["box"]), provenance_from_dict(data["provenance"])
    )


def box_to_dict(box: Boxes3D) -> dict[str, Any]:
    """A length-1 :class:`Boxes3D` as a dict of its fields (``objects[].box`` of the record)."""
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


def provenance_to_dict(provenance: Provenance) -> dict[str, Any]:
    """A :class:`Provenance` as JSON-safe dict (``objects[].provenance`` of the record)."""
    data = _plain(Provenance, provenance)
    data["rule"] = str(provenance.rule)
    if provenance.refinement is not None:
        data["refinement"] = _plain(Refinement, provenance.refinement)
    return data


def provenance_from_dict(data: dict[str, Any]) -> Provenance:
    """The :class:`Provenance` of :func:`provenance_to_dict`'s output."""
    p = dict(data)
    p["rule"] = Rule(p["rule"])
    if p.get("lifted_center") is not None:
        p["lifted_center"] = tuple(float(v) for v in p["lifted_center"])
    if p.get("refinement") is not None:
        p["refinement"] = Refinement(**p["refinement"])
    return Provenance(**p)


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
