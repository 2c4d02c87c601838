"""Operation arguments ⇄ JSON: dataclass fields read back with their types checked.

The field types an operation may have: ``int``, ``float`` (finite), ``str``, ``X | None``,
``tuple[X, ...]``, fixed-length tuples and nested dataclasses. A value that does not fit
raises :class:`~fusion_core.errors.OperationError` naming the argument and what was expected.
"""

from __future__ import annotations

import functools
import math
import types
import typing
from dataclasses import MISSING, fields, is_dataclass
from typing import Any

import numpy as np

from fusion_core.errors import OperationError


def plain(value):
    """A JSON-safe copy of an argument: tuples → lists, dataclasses → dicts, numpy → Python."""
    if is_dataclass(value):
        return {f.name: plain(getattr(value, f.name)) for f in fields(value)}
    if isinstance(value, tuple | list):
        return [plain(v) for v in value]
    return value.item() if isinstance(value, np.generic) else value


@functools.cache
def _type_hints(cls) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def dataclass_from_dict(cls, data: Any, where: str):
    """An instance of dataclass ``cls`` from the JSON object ``data``; ``where`` prefixes the
    argument names in errors (e.g. ``"set_box: "``)."""
    if not isinstance(data, dict):
        raise OperationError(f"{where.rstrip(': ')}: expected an object, got {data!r}")
    hints = _type_hints(cls)
    known = {f.name: f for f in fields(cls)}
    unknown = sorted(set(data) - set(known))
    if unknown:
        raise OperationError(
            f"{where}unknown argument {unknown[0]!r}; expected {', '.join(known) or 'none'}"
        )
    missing = [
        name
        for name, f in known.items()
        if name not in data and f.default is MISSING and f.default_factory is MISSING
    ]
    if missing:
        raise OperationError(f"{where}missing argument {missing[0]!r}")
    values = {name: _parse(value, hints[name], f"{where}{name}") for name, value in data.items()}
    return cls(**values)


def _parse(value: Any, kind, key: str):
    """``value`` read from JSON as the type ``kind`` of an operation's field."""
    if isinstance(kind, types.UnionType):  # X | None
        (inner,) = [a for a in typing.get_args(kind) if a is not type(None)]
        return None if value is None else _parse(value, inner, key)
    if typing.get_origin(kind) is tuple:
        args = typing.get_args(kind)
        if not isinstance(value, list):
            raise OperationError(f"{key}: expected an array, got {value!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            args = (args[0],) * len(value)
        elif len(value) != len(args):
            raise OperationError(f"{key}: expected {len(args)} values, got {len(value)}")
        return tuple(
            _parse(v, a, f"{key}[{i}]") for i, (v, a) in enumerate(zip(value, args, strict=True))
        )
    if is_dataclass(kind):
        return dataclass_from_dict(kind, value, f"{key}.")
    number = isinstance(value, int | float) and not isinstance(value, bool)
    if kind is int and number and isinstance(value, int):
        return value
    if kind is float and number and math.isfinite(value):
        return float(value)
    if kind is str and isinstance(value, str):
        return value
    expected = {int: "an integer", float: "a finite number", str: "a string"}[kind]
    raise OperationError(f"{key}: expected {expected}, got {value!r}")
