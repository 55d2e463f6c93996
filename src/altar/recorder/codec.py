"""Dataclasses ⇄ JSON with exact float64s, so a recording can rebuild what it recorded.

JSON numbers written by Python's `repr` round-trip every finite float64 exactly. Non-finite
floats (an estimate's age is `inf` before the first fix) are not JSON: they travel as the strings
"inf", "-inf" and "nan", which `float()` reads back. Decoding goes by the dataclass's fields, so
a field added later (with a default) reads old files, and a field a file has but the class no
longer knows is ignored: recordings survive the estimator growing new outputs.
"""

from __future__ import annotations

import dataclasses
import enum
import json
import math
import struct
import types
import typing
from typing import Any, TypeVar

T = TypeVar("T")

_NON_FINITE = {"inf": math.inf, "-inf": -math.inf, "nan": math.nan}


_FIELDS: dict[type, tuple[str, ...]] = {}


def _field_names(cls: type) -> tuple[str, ...]:
    names = _FIELDS.get(cls)
    if names is None:
        names = _FIELDS[cls] = tuple(f.name for f in dataclasses.fields(cls))
    return names


def plain(value: Any) -> Any:
    """A JSON-ready copy: dataclasses as dicts, tuples as lists, non-finite floats as strings."""
    kind = type(value)
    # The common cases first: this runs for every recorded message, 20 times a second each.
    if kind is float:
        if value - value == 0.0:  # finite (inf − inf and nan − nan are nan)
            return value
        return "nan" if value != value else ("inf" if value > 0 else "-inf")
    if kind is int or kind is str or kind is bool or value is None:
        return value
    if kind in _FIELDS or (dataclasses.is_dataclass(value) and not isinstance(value, type)):
        return {name: plain(getattr(value, name)) for name in _field_names(kind)}
    if isinstance(value, enum.Enum):
        return plain(value.value)
    if isinstance(value, float | int):
        return plain(float(value)) if isinstance(value, float) else int(value)
    if isinstance(value, dict):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple | frozenset | set):
        return [plain(v) for v in value]
    if isinstance(value, bytes):
        return value.hex()
    return str(value)


def dumps(value: Any) -> bytes:
    """Compact JSON bytes of `plain(value)` (strict JSON: no NaN literals)."""
    return json.dumps(plain(value), separators=(",", ":"), allow_nan=False).encode()


def loads(data: bytes | str) -> Any:
    return json.loads(data)


def to_float(value: Any) -> float:
    if isinstance(value, str):
        return _NON_FINITE[value]
    return float(value)


def bits(value: float) -> str:
    """The float64's bit pattern as 16 hex digits (what replay compares)."""
    return struct.pack(">d", value).hex()


def from_bits(text: str) -> float:
    return float(struct.unpack(">d", bytes.fromhex(text))[0])


def build(cls: type[T], data: Any) -> T:
    """An instance of dataclass `cls` from `plain()` output; unknown keys are ignored."""
    hints = typing.get_type_hints(cls)
    kwargs: dict[str, Any] = {}
    for f in dataclasses.fields(cls):  # type: ignore[arg-type]
        if f.name in data:
            kwargs[f.name] = _convert(hints[f.name], data[f.name])
    return cls(**kwargs)


def _convert(tp: Any, value: Any) -> Any:
    if value is None:
        return None
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        kinds = [a for a in args if a is not type(None)]
        if len(kinds) == 1:
            return _convert(kinds[0], value)
        if float in kinds and (isinstance(value, int | float | str)):
            return to_float(value) if not isinstance(value, int) or int not in kinds else value
        return value
    if tp is float:
        return to_float(value)
    if tp is int:
        return int(value)
    if tp is bool:
        return bool(value)
    if tp is str:
        return str(value)
    if isinstance(tp, type) and issubclass(tp, enum.Enum):
        return tp(value)
    if isinstance(tp, type) and dataclasses.is_dataclass(tp):
        return build(tp, value)
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(args[0], v) for v in value)
        if args:
            return tuple(_convert(a, v) for a, v in zip(args, value, strict=True))
        return tuple(value)
    if origin in (frozenset, set):
        return origin(_convert(args[0], v) for v in value) if args else origin(value)
    if origin is list:
        return [_convert(args[0], v) for v in value] if args else list(value)
    return value
