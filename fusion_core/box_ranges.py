"""The physical ranges of a 3D box's fields in a KITTI scene: one definition for every reader
of boxes (label_2 and result files, review files, OpenLABEL imports) and every correction.

A box is KITTI's (rect frame, metres, radians; docs/architecture.md): ``x`` right, ``y`` down
and ``z`` forward of the camera, the bottom centre; ``height``, ``width``, ``length``;
``rotation_y`` and the observation angle ``alpha``; the detector's ``score``; the image
fields ``truncated`` and ``occluded``. Field names are those of a label_2 line
(:data:`fusion_core.kitti.LABEL_FIELDS`). A value outside its range is no box of the scene but
a typo, an overflow or garbage: it is refused where it enters, with the field named, rather
than written out as ``inf`` or ``nan`` later.

DontCare rows are image regions, not boxes: KITTI writes -1, -1000 and -10 in their 3D fields,
and they are not checked.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

from fusion_core.classes import DONTCARE
from fusion_core.model import Boxes3D
from fusion_core.settings import Range

#: ``x`` and ``z``, metres. The HDL-64E returns to about 120 m; KITTI's farthest label is at
#: z = 146.9 m and its widest at |x| = 44 m (labels_full, 7481 frames). 300 m is twice the
#: farthest label: room for any sensor of the class, none for an overflow or a unit slip.
GROUND_PLANE_M = Range(-300, 300)
#: ``y`` (down), metres. The camera is 1.65 m above the road and KITTI's labels lie at
#: y = -2.1 … 5.9 m; 50 m up or down is a 17 % grade held over the whole 300 m.
VERTICAL_M = Range(-50, 50)
#: ``height``, ``width``, ``length``, metres: positive; KITTI's largest label is a Tram of
#: 35.2 m by 4.2 m high, and no road vehicle reaches 50 m.
SIZE_M = Range(0, 50, low_open=True)
#: ``rotation_y`` and ``alpha``, radians: written wrapped into [-π, π] (KITTI's labels), but
#: some detectors write an unwrapped angle (up to 3.75 in the shared Frustum results); more than
#: a turn either way is no heading.
ANGLE_RAD = Range(-2 * math.pi, 2 * math.pi)
#: ``score``: a probability, or a detector's own confidence (Point-GNN writes up to 187,
#: PointRCNN logits below 0). A logit beyond ±1000 is no confidence (exp overflows at 709).
SCORE = Range(-1000, 1000)
#: ``truncated``: the fraction of the box outside the image (the object benchmark), or the
#: tracking benchmark's levels 0, 1, 2 (its OpenLABEL conversions keep them).
TRUNCATED = Range(0, 2)
#: ``occluded``: KITTI's levels 0 (fully visible) … 3 (unknown), integers.
OCCLUDED = Range(0, 3)
#: label ids: counted from 0 in a frame; beyond a 32-bit integer is no id any tool counts to
LABEL_ID = Range(0, 2**31 - 1)

#: field → its range
RANGES: dict[str, Range] = {
    "truncated": TRUNCATED,
    "occluded": OCCLUDED,
    "alpha": ANGLE_RAD,
    "height": SIZE_M,
    "width": SIZE_M,
    "length": SIZE_M,
    "x": GROUND_PLANE_M,
    "y": VERTICAL_M,
    "z": GROUND_PLANE_M,
    "rotation_y": ANGLE_RAD,
    "score": SCORE,
}
#: field → the values that mean "unknown" besides its range: detectors write -1 for truncated
#: and occluded, KITTI -10 for alpha (NaN in memory)
UNKNOWN: dict[str, tuple[float, ...]] = {"truncated": (-1,), "occluded": (-1,), "alpha": (-10,)}
#: field → where a :class:`Boxes3D` (and its JSON, ``box_to_dict``) holds it
BOX_KEYS = {name: f"location[{i}]" for i, name in enumerate("xyz")} | {
    name: f"dimensions[{i}]" for i, name in enumerate(("height", "width", "length"))
}
_UNITS = {"x": " m", "y": " m", "z": " m", "height": " m", "width": " m", "length": " m"}
_UNITS |= {"alpha": " rad", "rotation_y": " rad"}


def value_problem(field: str, value: float) -> str | None:
    """What is wrong with ``value`` as the box field ``field`` (a key of :data:`RANGES`), in
    words (``expected a number in [-300, 300] m, got 1e+308``); None when it fits."""
    if field == "alpha" and isinstance(value, float) and math.isnan(value):
        return None
    if value in UNKNOWN.get(field, ()):
        return None
    bounds = RANGES[field]
    whole = field != "occluded" or float(value).is_integer()
    if whole and value in bounds:
        return None
    kind = "an integer" if field == "occluded" else "a number"
    unknown = "".join(f" or {v:g}" for v in UNKNOWN.get(field, ()))
    return f"expected {kind} {bounds}{_UNITS.get(field, '')}{unknown}, got {value!r}"


def box_fields(box: Boxes3D, row: int = 0) -> dict[str, float]:
    """Row ``row`` of ``box`` by field name (those of :data:`RANGES`)."""
    geometry = (*box.location[row], *box.dimensions[row])
    values = dict(zip(("x", "y", "z", "height", "width", "length"), geometry, strict=True))
    values |= {name: getattr(box, name)[row] for name in ("rotation_y", "alpha", "score")}
    values |= {"truncated": box.truncated[row], "occluded": box.occluded[row]}
    return {name: float(v) if name != "occluded" else int(v) for name, v in values.items()}


def box_problem(box: Boxes3D, row: int = 0) -> tuple[str, str] | None:
    """The first field of box ``row`` out of its range and what is wrong (``("height",
    "expected …")``); None when every field fits, or for a DontCare region."""
    return fields_problem(str(box.class_name[row]), box_fields(box, row))


def fields_problem(class_name: str, values: Mapping[str, float]) -> tuple[str, str] | None:
    """The first of a box's fields (by name, those of :data:`RANGES`; others are not checked)
    out of its range and what is wrong; None when all fit, or for a DontCare region."""
    if class_name.lower() == DONTCARE.lower():
        return None
    for field, value in values.items():
        problem = value_problem(field, value) if field in RANGES else None
        if problem is not None:
            return field, problem
    return None


def class_name_problem(name: object) -> str | None:
    """What is wrong with ``name`` as a class name (a label_2 type: one word); None if nothing."""
    if isinstance(name, str) and name.split() == [name]:
        return None
    return f"expected a class name (one word), got {name!r}"
