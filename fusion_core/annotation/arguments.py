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
from collections.abc import Callable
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


def dataclass_from_dict(cls, data: Any, where: str):
    """An instance of dataclass ``cls`` from the JSON object ``data``; ``where`` prefixes the
    argument names in errors (e.g. ``"set_box: "``)."""
    if not isinstance(data, dict):
        raise OperationError(f"{where.rstrip(': ')}: expected an object, got {data!r}")
    readers, required = _fields(cls)
    unknown = [name for name in data if name not in readers]
    if unknown:
        expected = ", ".join(readers) or "none"
        raise OperationError(f"{where}unknown argument {unknown[0]!r}; expected {expected}")
    missing = [name for name in required if name not in data]
    if missing:
        raise OperationError(f"{where}missing argument {missing[0]!r}")
    return cls(**{name: readers[name](value, f"{where}{name}") for name, value in data.items()})


Reader = Callable[[Any, str], Any]


@functools.cache
def _fields(cls) -> tuple[dict[str, Reader], tuple[str, ...]]:
    """A reader per field of dataclass ``cls`` (built once per class), and the required ones."""
    hints = typing.get_type_hints(cls)
    readers = {f.name: _reader(hints[f.name]) for f in fields(cls)}
    required = tuple(
        f.name for f in fields(cls) if f.default is MISSING and f.default_factory is MISSING
    )
    return readers, required


@functools.cache
def _reader(kind) -> Reader:
    """``read(value, key)``: a JSON value as the field type ``kind``, or an OperationError
    naming ``key``."""
    if isinstance(kind, types.UnionType):  # X | None
        (inner,) = [a for a in typing.get_args(kind) if a is not type(None)]
        read_inner = _reader(inner)
        return lambda value, key: None if value is None else read_inner(value, key)
    if typing.get_origin(kind) is tuple:
        return _tuple_reader(typing.get_args(kind))
    if is_dataclass(kind):
        return lambda value, key: dataclass_from_dict(kind, value, f"{key}.")
    accepts, expected = {
        int: (lambda v: isinstance(v, int) and not isinstance(v, bool), "an integer"),
        float: (_is_finite_number, "a finite number"),
        str: (lambda v: isinstance(v, str), "a string"),
    }[kind]

    def read(value, key):
        if not accepts(value):
            raise OperationError(f"{key}: expected {expected}, got {value!r}")
        return kind(value)

    return read


def _tuple_reader(args: tuple) -> Reader:
    """The reader of ``tuple[X, ...]`` (``args`` (X, Ellipsis)) or of a fixed-length tuple."""
    variadic = len(args) == 2 and args[1] is Ellipsis
    readers = [_reader(a) for a in (args[:1] if variadic else args)]

    def read(value, key):
        if not isinstance(value, list):
            raise OperationError(f"{key}: expected an array, got {value!r}")
        if not variadic and len(value) != len(readers):
            raise OperationError(f"{key}: expected {len(readers)} values, got {len(value)}")
        items = readers * len(value) if variadic else readers
        return tuple(r(v, f"{key}[{i}]") for i, (r, v) in enumerate(zip(items, value, strict=True)))

    return read


def _is_finite_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
