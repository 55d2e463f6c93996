"""TOML text from plain data (the standard library only reads TOML): a draw as a scenario file.

Floats are written with repr, which round-trips exactly, so `tomllib.loads(dumps(doc)) == doc`
and `altar sim --scenario` replays the very draw a study ran.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from typing import Any

_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")
_ESCAPES = {
    '"': '\\"',
    "\\": "\\\\",
    "\b": "\\b",
    "\t": "\\t",
    "\n": "\\n",
    "\f": "\\f",
    "\r": "\\r",
}


def dumps(doc: Mapping[str, Any], inline: Sequence[str] = ("start", "origin")) -> str:
    """A TOML document: top-level tables as [sections], except those named in `inline`.

    Deeper tables are inline tables, arrays of tables inline arrays. Raises TypeError for a value
    TOML cannot hold here (None, dates, other objects).
    """
    head: list[str] = []
    sections: list[str] = []
    for key, value in doc.items():
        if isinstance(value, Mapping) and key not in inline:
            body = "".join(f"{_key(k)} = {_value(v)}\n" for k, v in value.items())
            sections.append(f"\n[{_key(key)}]\n{body}")
        else:
            head.append(f"{_key(key)} = {_value(value)}\n")
    return "".join(head) + "".join(sections)


def _key(key: object) -> str:
    if not isinstance(key, str):
        raise TypeError(f"TOML keys are strings, got {key!r}")
    return key if _BARE_KEY.fullmatch(key) else _string(key)


def _string(s: str) -> str:
    out = []
    for ch in s:
        if ch in _ESCAPES:
            out.append(_ESCAPES[ch])
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04X}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        return repr(v)  # "inf" and "-inf" are TOML too
    if isinstance(v, str):
        return _string(v)
    if isinstance(v, Mapping):
        if not v:
            return "{}"
        return "{ " + ", ".join(f"{_key(k)} = {_value(x)}" for k, x in v.items()) + " }"
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    raise TypeError(f"no TOML form for {v!r}")
