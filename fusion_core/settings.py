"""Settings files: TOML tables read into frozen dataclasses, every value checked as it is read.

A settings dataclass declares each field with :func:`setting`: its default and what a value
must be (a :class:`Range` for numbers, ``choices`` for strings, ``non_empty`` for arrays and
tables, a :class:`Check` for what those cannot say). :func:`load_toml` reads a file into one,
:func:`from_dict` builds one from plain data (``--set`` overrides, a run's ``run.json``) and
:func:`to_dict` is its inverse. The fusion config, the clusters detector's config and the
class priors are all read here, so every bad value is reported alike, before anything is
computed or written::

    FILE: KEY: expected WHAT, got VALUE
    paper.toml: lifting.cluster_eps_m: expected a number > 0, got -0.5

Field types: ``bool``, ``int`` (a TOML integer), ``float`` (a finite number; integers are
accepted), ``str``, ``Path``, ``tuple[X, ...]`` and ``tuple[X, Y]`` (arrays), a nested settings
dataclass (a table: its missing keys keep their defaults) and ``dict[str, X]`` (a table of named
entries; an entry the default holds is overridden key by key, a new one needs every key its
type has no default for).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import tomllib
import typing
from collections.abc import Callable
from dataclasses import dataclass, fields, is_dataclass, replace
from pathlib import Path
from typing import Any

from fusion_core.errors import ConfigError


@dataclass(frozen=True, slots=True)
class Range:
    """The numbers from ``low`` to ``high``, each bound included unless marked open."""

    low: float = -math.inf
    high: float = math.inf
    low_open: bool = False
    high_open: bool = False

    def __contains__(self, value: float) -> bool:
        above = value > self.low if self.low_open else value >= self.low
        below = value < self.high if self.high_open else value <= self.high
        return above and below

    def __str__(self) -> str:
        low, high = f"{self.low:g}", f"{self.high:g}"
        if math.isinf(self.high):
            return f"> {low}" if self.low_open else f">= {low}"
        if math.isinf(self.low):
            return f"< {high}" if self.high_open else f"<= {high}"
        return f"in {'(' if self.low_open else '['}{low}, {high}{')' if self.high_open else ']'}"


#: distances, sizes, radii, divisors
POSITIVE = Range(0, low_open=True)
#: margins and tolerances where 0 means "none"
NON_NEGATIVE = Range(0)
#: probabilities, scores, fractions, IoUs
UNIT_INTERVAL = Range(0, 1)
#: counts of points, samples, iterations
COUNT = Range(1)


@dataclass(frozen=True, slots=True)
class Check:
    """A condition on a whole value that a range cannot state: ``test(value)`` holds for the
    converted value, and ``expected`` says in words what it asks."""

    test: Callable[[Any], bool]
    expected: str


#: an array whose values do not decrease, such as a (min, max) pair
INCREASING = Check(
    lambda v: all(a <= b for a, b in zip(v, v[1:], strict=False)), "values in increasing order"
)


@dataclass(frozen=True, slots=True)
class Constraint:
    """What a setting's value must be, beyond its type (``dataclasses.field`` metadata)."""

    bounds: Range | None = None  # of the number, or of every number in the array
    choices: tuple[str, ...] = ()
    non_empty: bool = False
    check: Check | None = None


_METADATA_KEY = "setting"


def setting(
    default: Any = dataclasses.MISSING,
    bounds: Range | None = None,
    *,
    default_factory: Callable[[], Any] | Any = dataclasses.MISSING,
    choices: tuple[str, ...] = (),
    non_empty: bool = False,
    check: Check | None = None,
) -> Any:
    """A dataclass field whose value is checked when it is loaded, e.g.
    ``cluster_eps_m: float = setting(0.5, POSITIVE)``; no default makes the key required."""
    constraint = Constraint(bounds, tuple(choices), non_empty, check)
    return dataclasses.field(
        default=default, default_factory=default_factory, metadata={_METADATA_KEY: constraint}
    )


def constraint_of(f: dataclasses.Field) -> Constraint | None:
    """What a field declared with :func:`setting` asks of its value; None for a plain field."""
    return f.metadata.get(_METADATA_KEY)


def read_toml(path: str | Path, what: str) -> dict[str, Any]:
    """The top-level table of a TOML file; :class:`ConfigError` naming it when it is missing
    (``PATH: no such WHAT``) or is no TOML."""
    path = Path(path)
    try:
        return tomllib.loads(path.read_text(encoding="utf-8-sig"))
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such {what}") from None
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise ConfigError(f"{path}: not a readable TOML file ({exc})") from None


def load_toml(path: str | Path, kind: Any, what: str) -> Any:
    """``kind`` (a settings dataclass, or ``dict[str, Dataclass]``) read from a TOML file."""
    return from_dict(kind, read_toml(path, what), source=path)


def from_dict(kind: Any, data: Any, source: str | Path | None = None) -> Any:
    """``kind`` built from plain nested dicts and lists, every value checked; missing keys keep
    their defaults. Errors read ``SOURCE: KEY: ...`` (``KEY: ...`` without a source)."""
    try:
        return _value(kind, data, "", Constraint())
    except ConfigError as exc:
        if source is None:
            raise
        raise ConfigError(f"{source}: {exc}") from None


def to_dict(value: Any) -> Any:
    """A settings value as TOML-/JSON-safe data: dataclasses become dicts, tuples lists, paths
    strings; :func:`from_dict` reads it back."""
    if is_dataclass(value):
        return {f.name: to_dict(getattr(value, f.name)) for f in fields(value)}
    if isinstance(value, dict):
        return {name: to_dict(v) for name, v in value.items()}
    if isinstance(value, tuple):
        return [to_dict(v) for v in value]
    return str(value) if isinstance(value, Path) else value


def _value(kind: Any, value: Any, key: str, constraint: Constraint, base: Any = None) -> Any:
    """``value`` converted to ``kind`` and checked against ``constraint``; ``key`` names it."""
    if is_dataclass(kind):
        converted = _table(kind, value, key, base)
    elif typing.get_origin(kind) is dict:
        converted = _named_tables(kind, value, key, base)
    elif typing.get_origin(kind) is tuple:
        converted = _array(kind, value, key, constraint)
    else:
        converted = _scalar(kind, value, key, constraint)
    if constraint.non_empty and not converted:
        container = "table" if isinstance(value, dict) else "array"
        raise ConfigError(f"{_where(key)}: expected a non-empty {container}, got {value!r}")
    if constraint.check is not None and not constraint.check.test(converted):
        raise ConfigError(f"{_where(key)}: expected {constraint.check.expected}, got {value!r}")
    return converted


def _table(cls: type, data: Any, key: str, base: Any) -> Any:
    if not isinstance(data, dict):
        raise ConfigError(f"{_where(key)}: expected a table, got {data!r}")
    known = {f.name: f for f in fields(cls)}
    unknown = sorted(set(data) - set(known))
    if unknown:
        raise ConfigError(
            f"unknown key '{_join(key, unknown[0])}'; expected one of {', '.join(sorted(known))}"
        )
    if base is None:
        missing = [name for name, f in known.items() if not _has_default(f) and name not in data]
        if missing:
            raise ConfigError(
                f"{_where(key)}: expected a table with the keys {', '.join(known)}; "
                f"missing {', '.join(missing)}"
            )
    hints = _type_hints(cls)
    values = {}
    for name, value in data.items():
        f = known[name]
        inner = getattr(base, name) if base is not None else _default(f)
        constraint = constraint_of(f) or Constraint()
        values[name] = _value(hints[name], value, _join(key, name), constraint, inner)
    return cls(**values) if base is None else replace(base, **values)


def _named_tables(kind: Any, data: Any, key: str, base: dict | None) -> dict:
    if not isinstance(data, dict):
        raise ConfigError(f"{_where(key)}: expected a table of named tables, got {data!r}")
    name_type, entry_type = typing.get_args(kind)
    if name_type is not str:
        raise TypeError(f"unsupported settings type {kind}")
    entries = dict(base or {})
    for name, value in data.items():
        entries[name] = _value(entry_type, value, _join(key, name), Constraint(), entries.get(name))
    return entries


def _array(kind: Any, value: Any, key: str, constraint: Constraint) -> tuple:
    args = typing.get_args(kind)
    if not isinstance(value, list | tuple):
        raise ConfigError(f"{_where(key)}: expected an array, got {value!r}")
    if len(args) == 2 and args[1] is Ellipsis:
        args = (args[0],) * len(value)
    elif len(value) != len(args):
        raise ConfigError(f"{_where(key)}: expected {len(args)} values, got {value!r}")
    element = Constraint(bounds=constraint.bounds)
    pairs = enumerate(zip(value, args, strict=True))
    return tuple(_value(arg, v, f"{key}[{i}]", element) for i, (v, arg) in pairs)


def _scalar(kind: Any, value: Any, key: str, constraint: Constraint) -> Any:
    numeric = kind in (int, float)
    bounds = f" {constraint.bounds}" if numeric and constraint.bounds is not None else ""
    if constraint.choices:
        expected = f"one of {', '.join(constraint.choices)}"
    else:
        expected = _type_name(kind) + bounds
    if kind is bool:
        ok = isinstance(value, bool)
    elif kind is int:
        ok = isinstance(value, int) and not isinstance(value, bool)
    elif kind is float:
        ok = isinstance(value, int | float) and not isinstance(value, bool)
    elif kind in (str, Path):
        ok = isinstance(value, str)
    else:
        raise TypeError(f"unsupported settings type {kind}")
    if not ok:
        raise ConfigError(f"{_where(key)}: expected {expected}, got {value!r}")
    if numeric:
        try:
            number = float(value)
        except OverflowError:
            number = math.inf
        if not math.isfinite(number):
            expected = f"a finite number{bounds}"
        if not math.isfinite(number) or number not in (constraint.bounds or Range()):
            raise ConfigError(f"{_where(key)}: expected {expected}, got {value!r}")
    if constraint.choices and value not in constraint.choices:
        raise ConfigError(f"{_where(key)}: expected {expected}, got {value!r}")
    return kind(value)


@functools.cache
def _type_hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def _has_default(f: dataclasses.Field) -> bool:
    return f.default is not dataclasses.MISSING or f.default_factory is not dataclasses.MISSING


def _default(f: dataclasses.Field) -> Any:
    """The field's default value (what a table's missing keys keep), or None."""
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return None if f.default is dataclasses.MISSING else f.default


def _join(key: str, name: str) -> str:
    return f"{key}.{name}" if key else name


def _where(key: str) -> str:
    return key or "the file"


def _type_name(kind: type) -> str:
    names = {
        bool: "a boolean",
        int: "an integer",
        float: "a number",
        str: "a string",
        Path: "a path string",
    }
    return names[kind]
