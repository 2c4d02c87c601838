"""What the OpenLABEL export, checks and import share: the rounding of geometry, the prefix of
provenance data, and the readers of a document's values, each failure an
:class:`OpenLabelError` naming the file and the field."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

from fusion_core.errors import OpenLabelError
from fusion_core.kitti import MAX_CONDITION

#: Decimals of exported and imported geometry (metres, radians): µm and µrad.
DECIMALS = 6
#: The prefix of the element data that hold a label's fusion provenance.
PROVENANCE = "provenance."


def inside(number: int, intervals: Sequence[tuple[int, int]]) -> bool:
    return any(start <= number <= end for start, end in intervals)


def transform_matrix(data: Any, field: str, source: str | Path) -> np.ndarray:
    """(4, 4) of a transform: ``matrix4x4`` (16 numbers, row-major, ending 0 0 0 1),
    ``quaternion`` (x, y, z, w) + ``translation``, or ``euler_angles`` (+ ``sequence``, default
    ZYX) + ``translation``."""
    data = mapping(data, field, source)
    if "matrix4x4" in data:
        matrix = numbers(data["matrix4x4"], (16,), f"{field}.matrix4x4", source).reshape(4, 4)
        if not np.array_equal(matrix[3], [0, 0, 0, 1]):
            fail(source, f"{field}.matrix4x4", f"last row {matrix[3].tolist()}: expected 0 0 0 1")
        if np.linalg.cond(matrix[:3, :3]) > MAX_CONDITION:
            fail(source, f"{field}.matrix4x4", "singular: it has no inverse, so is no pose")
        return matrix
    matrix = np.eye(4)
    matrix[:3, 3] = numbers(data.get("translation"), (3,), f"{field}.translation", source)
    if "quaternion" in data:
        quaternion = numbers(data["quaternion"], (4,), f"{field}.quaternion", source)
        if not np.linalg.norm(quaternion):
            fail(source, f"{field}.quaternion", "quaternion of norm 0")
        matrix[:3, :3] = quaternion_matrix(quaternion / np.linalg.norm(quaternion))
        return matrix
    angles = numbers(data.get("euler_angles"), (3,), f"{field}.euler_angles", source)
    sequence = data.get("sequence", "ZYX")
    if not isinstance(sequence, str) or len(sequence) != 3 or set(sequence) - set("XYZ"):
        fail(
            source,
            f"{field}.sequence",
            f"expected three of X, Y, Z such as 'ZYX', got {sequence!r}",
        )
    matrix[:3, :3] = euler_matrix(angles, sequence)
    return matrix


def euler_matrix(angles: np.ndarray, sequence: str) -> np.ndarray:
    """R = R_{sequence[0]}(angles[0]) · R_{sequence[1]}(angles[1]) · R_{sequence[2]}(angles[2])."""
    rotation = np.eye(3)
    for axis, angle in zip(sequence, angles, strict=True):
        cos, sin = math.cos(angle), math.sin(angle)
        i, j = [(1, 2), (2, 0), (0, 1)]["XYZ".index(axis)]
        step = np.eye(3)
        step[i, i], step[i, j], step[j, i], step[j, j] = cos, -sin, sin, cos
        rotation = rotation @ step
    return rotation


def quaternion_matrix(q: np.ndarray) -> np.ndarray:
    """The rotation of a unit quaternion (x, y, z, w)."""
    x, y, z, w = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def fail(source: str | Path, field: str, problem: str) -> NoReturn:
    raise OpenLabelError(source, f"{field}: {problem}")


def mapping(value: Any, field: str, source: str | Path) -> Mapping[str, Any]:
    if not isinstance(value, dict):
        fail(source, field, f"expected a JSON object, got {type(value).__name__}")
    return value


def numbers(value: Any, lengths: Sequence[int], field: str, source: str | Path) -> np.ndarray:
    if not isinstance(value, list) or not all(is_number(v) for v in value):
        fail(source, field, f"expected a list of numbers, got {value!r:.80}")
    if len(value) not in lengths:
        expected = (
            " or ".join(map(str, lengths)) if len(lengths) < 3 else f"{lengths[0]}–{lengths[-1]}"
        )
        fail(source, field, f"expected {expected} values, got {len(value)}")
    array = np.array(value, np.float64)
    if not np.all(np.isfinite(array)):
        fail(source, field, "values must be finite")
    return array


def is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)
