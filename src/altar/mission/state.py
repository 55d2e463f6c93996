"""The robot's persistent state: what survives a crash, its file format and its validation (core).

Kept across restarts (docs/runtime.md, "Persistent state"): the route (waypoints in latitude and
longitude, as the MCC sent them), the cursor, the mission origin the route was placed in, the
geofence in force (its vertices, and where they came from), and the writable parameters. The
calibration and the MAVLink signing timestamp have files of their own in the same directory.

The format is JSON with a SHA-256 of its canonical payload: a truncated file fails to parse, and
a garbled one that still parses fails the checksum, so neither is ever taken for a route. Pure:
text in, `RobotState` out (or `StateError`); the shell (`altar.runtime.state_store`) does the I/O.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

FORMAT = "altar-robot-state"
VERSION = 1

LatLon = tuple[float, float]


class StateError(ValueError):
    """A state text that is not a valid robot state (truncated, garbled, or out of range)."""


@dataclass(frozen=True, slots=True)
class Geofence:
    """The geofence in force: its (lat, lon) vertices and their source (a file, robot.toml)."""

    vertices: tuple[LatLon, ...]
    source: str = ""

    def __post_init__(self) -> None:
        if len(self.vertices) < 3:
            raise StateError(f"a geofence needs at least 3 vertices, got {len(self.vertices)}")
        for p in self.vertices:
            _check_latlon(p, "geofence vertex")


@dataclass(frozen=True, slots=True)
class RobotState:
    """What the runtime keeps. `cursor` is the route's active segment (its start waypoint)."""

    origin: LatLon | None = None
    route: tuple[LatLon, ...] = ()
    cursor: int = 0
    geofence: Geofence | None = None
    #: Writable parameters as last set (name, value), e.g. MAVLink's SPEED_SCALE.
    parameters: tuple[tuple[str, float], ...] = ()

    def __post_init__(self) -> None:
        if self.origin is not None:
            _check_latlon(self.origin, "origin")
        for p in self.route:
            _check_latlon(p, "waypoint")
        if isinstance(self.cursor, bool) or not isinstance(self.cursor, int):
            raise StateError(f"cursor {self.cursor!r} is not an integer")
        if not 0 <= self.cursor < max(len(self.route), 1):
            raise StateError(f"cursor {self.cursor} is outside a route of {len(self.route)}")
        names = [n for n, _ in self.parameters]
        if len(set(names)) != len(names):
            raise StateError(f"parameters repeat a name: {names}")
        for name, value in self.parameters:
            if not name or not isinstance(value, float) or not math.isfinite(value):
                raise StateError(f"parameter {name!r} = {value!r} is not a finite number")

    def parameter(self, name: str) -> float | None:
        for n, v in self.parameters:
            if n == name:
                return v
        return None


def _check_latlon(p: Any, what: str) -> None:
    ok = (
        isinstance(p, tuple)
        and len(p) == 2
        and all(isinstance(v, float) and math.isfinite(v) for v in p)
    )
    if not ok or not (-90.0 <= p[0] <= 90.0 and -180.0 <= p[1] <= 180.0):
        raise StateError(f"{what} {p!r} is not a latitude, longitude in degrees")


def _payload(state: RobotState) -> dict[str, Any]:
    g = state.geofence
    return {
        "format": FORMAT,
        "version": VERSION,
        "origin": list(state.origin) if state.origin is not None else None,
        "route": [list(p) for p in state.route],
        "cursor": state.cursor,
        "geofence": None
        if g is None
        else {"source": g.source, "vertices": [list(p) for p in g.vertices]},
        "parameters": {n: v for n, v in state.parameters},
    }


def _digest(payload: Mapping[str, Any]) -> str:
    canonical = json.dumps(payload, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(canonical.encode("utf-8")).hexdigest()


def dump_state(state: RobotState) -> str:
    """The state file's text: the payload and its checksum, one key per line for a human eye."""
    payload = _payload(state)
    doc = dict(payload, sha256=_digest(payload))
    return json.dumps(doc, indent=1, allow_nan=False) + "\n"


def parse_state(text: str) -> RobotState:
    """The state a file's text holds; StateError if it is truncated, garbled or invalid."""
    try:
        doc = json.loads(text)
    except ValueError as e:
        raise StateError(f"not a state file (truncated or garbled JSON: {e})") from None
    if not isinstance(doc, dict):
        raise StateError("not a state file (no JSON object)")
    digest = doc.pop("sha256", None)
    if doc.get("format") != FORMAT:
        raise StateError(f"not a state file (format is {doc.get('format')!r}, not {FORMAT!r})")
    if doc.get("version") != VERSION:
        raise StateError(f"state version {doc.get('version')!r} is not {VERSION}")
    try:
        actual = _digest(doc)
    except ValueError as e:
        raise StateError(f"garbled state: {e}") from None
    if digest != actual:
        raise StateError("garbled state: the checksum does not match the contents")
    try:
        g = doc["geofence"]
        return RobotState(
            origin=_pair(doc["origin"]) if doc["origin"] is not None else None,
            route=tuple(_pair(p) for p in doc["route"]),
            cursor=doc["cursor"],
            geofence=None
            if g is None
            else Geofence(tuple(_pair(p) for p in g["vertices"]), str(g["source"])),
            parameters=tuple((str(n), _number(v)) for n, v in doc["parameters"].items()),
        )
    except (KeyError, TypeError, AttributeError) as e:
        raise StateError(f"state lacks or mistypes a field: {e!r}") from None


def _number(v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise StateError(f"{v!r} is not a number")
    return float(v)


def _pair(p: Any) -> LatLon:
    if not isinstance(p, list) or len(p) != 2:
        raise StateError(f"{p!r} is not [latitude, longitude]")
    return (_number(p[0]), _number(p[1]))
