"""A :class:`FrameReview` ⇄ JSON-safe dicts, at full float precision (NaN as null).

Boxes and provenance have the layout of the fusion record's objects
(:mod:`fusion_core.runs.frame_record`); a value read back writes the same JSON again, byte for byte.
"""

from __future__ import annotations

from dataclasses import asdict
from typing import Any

from fusion_core.annotation.labels import Label, ReviewState
from fusion_core.annotation.review import FrameReview, FrameState
from fusion_core.box_ranges import BOX_KEYS, box_problem, class_name_problem
from fusion_core.model import Candidate
from fusion_core.runs.frame_record import (
    box_from_dict,
    box_to_dict,
    provenance_from_dict,
    provenance_to_dict,
)


def label_to_dict(label: Label) -> dict[str, Any]:
    provenance = label.provenance
    track = {} if label.track_id is None else {"track_id": label.track_id}
    return {
        "label_id": label.label_id,
        "state": str(label.state),
        "box": box_to_dict(label.box),
        "provenance": None if provenance is None else provenance_to_dict(provenance),
        **track,
    }


def label_from_dict(data: dict[str, Any]) -> Label:
    """The label of :func:`label_to_dict`'s output, held to the rules the operations keep: a
    class name of one word, every box field within its physical range
    (:mod:`fusion_core.box_ranges`); ``ValueError`` naming the field otherwise."""
    provenance = data["provenance"]
    problem = class_name_problem(data["box"]["class_name"])
    if problem is not None:
        raise ValueError(f"box.class_name: {problem}")
    box = box_from_dict(data["box"])
    out_of_range = box_problem(box)
    if out_of_range is not None:
        field, problem = out_of_range
        key = BOX_KEYS.get(field, field)
        raise ValueError(f"box.{key}{'' if key == field else f' ({field})'}: {problem}")
    return Label(
        _integer(data["label_id"], "label_id"),
        box,
        ReviewState(data["state"]),
        None if provenance is None else provenance_from_dict(provenance),
        None if data.get("track_id") is None else _integer(data["track_id"], "track_id"),
    )


def review_to_dict(review: FrameReview) -> dict[str, Any]:
    """The review's fields; ``labels`` and ``dropped`` in order."""
    return {
        "frame_id": review.frame_id,
        "state": str(review.state),
        "next_label_id": review.next_label_id,
        "labels": [label_to_dict(label) for label in review.labels],
        "dropped": [asdict(candidate) for candidate in review.dropped],
    }


def review_from_dict(data: dict[str, Any]) -> FrameReview:
    """The review of :func:`review_to_dict`'s output; ``KeyError``, ``TypeError`` or
    ``ValueError`` (with the index of a bad label as a note) when it does not fit."""
    labels = []
    for index, label in enumerate(data["labels"]):
        try:
            labels.append(label_from_dict(label))
        except (KeyError, TypeError, ValueError) as error:
            raise ValueError(f"labels[{index}]: {_what(error)}") from None
    try:
        dropped = tuple(Candidate(**candidate) for candidate in data["dropped"])
    except TypeError as error:
        raise ValueError(f"dropped: {error}") from None
    return FrameReview(
        str(data["frame_id"]),
        tuple(labels),
        dropped,
        FrameState(data["state"]),
        _integer(data["next_label_id"], "next_label_id"),
    )


def _integer(value: Any, key: str) -> int:
    if not isinstance(value, int) or isinstance(value, bool):
        raise ValueError(f"{key}: expected an integer, got {value!r}")
    return value


def _what(error: Exception) -> str:
    return f"no key {error}" if isinstance(error, KeyError) else str(error)
