"""Distribution files of `altar study` (simulation.md, "Studies"): parsed strictly, no I/O.

A value is a literal, `{ uniform = [a, b] }`, `{ integers = [a, b] }` (both ends included) or
`{ choice = [v, …] }` where each `v` is itself a value; an array is a value element-wise and a
table (such as `degauss`) key-wise. Unknown tables and keys are errors naming the key, so a typo
never silently becomes an ideal sensor.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

Scalar = str | int | float | bool


class DistributionError(ValueError):
    """A bad distribution (or a draw the scenario contract rejects): file, key, problem."""

    def __init__(self, source: str, key: str, problem: str) -> None:
        super().__init__(f"{source}: {key}: {problem}")
        self.source = source
        self.key = key
        self.problem = problem


@dataclass(frozen=True, slots=True)
class Literal:
    value: Scalar


@dataclass(frozen=True, slots=True)
class Uniform:
    low: float
    high: float


@dataclass(frozen=True, slots=True)
class Integers:
    """Uniform over the integers low..high, both included."""

    low: int
    high: int


@dataclass(frozen=True, slots=True)
class Choice:
    options: tuple[Value, ...]


@dataclass(frozen=True, slots=True)
class Array:
    items: tuple[Value, ...]


@dataclass(frozen=True, slots=True)
class Table:
    entries: tuple[tuple[str, Value], ...]

    def get(self, key: str) -> Value | None:
        return next((v for k, v in self.entries if k == key), None)


Value = Literal | Uniform | Integers | Choice | Array | Table

SPEC_KEYS = ("uniform", "integers", "choice")


def sample(value: Value, rng: np.random.Generator) -> Any:
    """One draw of a value as plain Python data (float, int, str, bool, list, dict)."""
    if isinstance(value, Literal):
        return value.value
    if isinstance(value, Uniform):
        return float(rng.uniform(value.low, value.high))
    if isinstance(value, Integers):
        return int(rng.integers(value.low, value.high, endpoint=True))
    if isinstance(value, Choice):
        return sample(value.options[int(rng.integers(len(value.options)))], rng)
    if isinstance(value, Array):
        return [sample(v, rng) for v in value.items]
    return {k: sample(v, rng) for k, v in value.entries}


# The generated parts of a draw, with their keys and defaults.
ROUTE_KEYS = ("segments", "length_m", "turn_deg", "heading_deg")
START_KEYS = ("lateral_m", "along_m", "heading_offset_deg", "v_mps")
MUD_KEYS = ("probability", "half_size_m", "yaw_slip")
ERROR_KEYS = ("antenna_m", "wheel_factor")
#: Top-level scenario keys a distribution may set in [scenario]. The rest are generated (name,
#: waypoints, start, seed) or chosen on the command line (controller).
SCENARIO_KEYS = ("speed_scale", "duration_limit_s", "start_segment", "origin")
TABLES = ("route", "start", "scenario", "sensors", "vehicle", "mud", "errors")

#: The first segment's direction when [route] does not fix it: any, so every compass heading
#: (and its wrap) is exercised.
DEFAULT_ROUTE_HEADING = Uniform(-180.0, 180.0)


@dataclass(frozen=True, slots=True)
class Route:
    segments: Value
    length_m: Value
    turn_deg: Value
    heading_deg: Value = DEFAULT_ROUTE_HEADING


@dataclass(frozen=True, slots=True)
class Start:
    lateral_m: Value = Literal(0.0)
    along_m: Value = Literal(0.0)
    heading_offset_deg: Value = Literal(0.0)
    v_mps: Value | None = None


@dataclass(frozen=True, slots=True)
class Mud:
    probability: Value
    half_size_m: Value
    yaw_slip: Value


@dataclass(frozen=True, slots=True)
class Errors:
    antenna_m: Value | None = None  # offset from the true antenna, per axis
    wheel_factor: Value | None = None  # the configured factor itself


@dataclass(frozen=True, slots=True)
class Distribution:
    name: str
    route: Route
    start: Start = field(default_factory=Start)
    scenario: Table = Table(())
    sensors: Table = Table(())
    vehicle: Table = Table(())
    mud: Mud | None = None
    errors: Errors = field(default_factory=Errors)
    source: str = "<distribution>"


class _Parser:
    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, key: str, problem: str) -> DistributionError:
        return DistributionError(self.source, key, problem)

    def table(self, data: Any, key: str, allowed: tuple[str, ...]) -> Mapping[str, Any]:
        if not isinstance(data, Mapping):
            raise self.fail(key, f"must be a table, got {data!r}")
        for k in data:
            if k not in allowed:
                raise self.fail(f"{key}.{k}", f"unknown key (allowed: {', '.join(allowed)})")
        return data

    def value(self, data: Any, key: str) -> Value:
        if isinstance(data, bool | str):
            return Literal(data)
        if isinstance(data, int | float):
            if not math.isfinite(data):
                raise self.fail(key, f"must be finite, got {data!r}")
            return Literal(data)
        if isinstance(data, list):
            return Array(tuple(self.value(v, f"{key}[{i}]") for i, v in enumerate(data)))
        if isinstance(data, Mapping):
            specs = [k for k in data if k in SPEC_KEYS]
            if not specs:
                return Table(tuple((str(k), self.value(v, f"{key}.{k}")) for k, v in data.items()))
            if len(data) != 1:
                raise self.fail(
                    key, f"a range is one of {', '.join(SPEC_KEYS)} alone, got {dict(data)!r}"
                )
            return self.spec(specs[0], data[specs[0]], f"{key}.{specs[0]}")
        raise self.fail(key, f"must be a number, string, boolean, array or table, got {data!r}")

    def spec(self, kind: str, arg: Any, key: str) -> Value:
        if kind == "choice":
            if not isinstance(arg, list) or not arg:
                raise self.fail(key, f"must be a non-empty array of values, got {arg!r}")
            return Choice(tuple(self.value(v, f"{key}[{i}]") for i, v in enumerate(arg)))
        if not isinstance(arg, list) or len(arg) != 2:
            raise self.fail(key, f"must be [low, high], got {arg!r}")
        lo, hi = arg
        if kind == "integers":
            if any(isinstance(v, bool) or not isinstance(v, int) for v in (lo, hi)):
                raise self.fail(key, f"bounds must be integers, got {arg!r}")
            if hi < lo:
                raise self.fail(key, f"high {hi} is below low {lo}")
            return Integers(lo, hi)
        for v in (lo, hi):
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise self.fail(key, f"bounds must be finite numbers, got {arg!r}")
        if hi < lo:
            raise self.fail(key, f"high {hi} is below low {lo}")
        return Uniform(float(lo), float(hi))

    def values(self, data: Any, key: str, allowed: tuple[str, ...]) -> dict[str, Value]:
        t = self.table(data, key, allowed)
        return {k: self.value(v, f"{key}.{k}") for k, v in t.items()}


def parse_distribution(data: Mapping[str, Any], name: str, source: str) -> Distribution:
    """Validate a decoded distribution document (raises DistributionError naming the key).

    The scenario keys in [sensors] and [vehicle] are checked on each draw by the scenario
    parser itself (sampler.draw_scenarios), so there is one list of them, in the simulator.
    """
    p = _Parser(source)
    if not isinstance(data, Mapping):
        raise p.fail("-", "must be a table")
    for k in data:
        if k not in TABLES:
            raise p.fail(k, f"unknown table (allowed: {', '.join(TABLES)})")
    if "route" not in data:
        raise p.fail("route", "missing: a distribution generates its routes")
    route = p.values(data["route"], "route", ROUTE_KEYS)
    for k in ("segments", "length_m", "turn_deg"):
        if k not in route:
            raise p.fail(f"route.{k}", "missing")
    start = p.values(data.get("start", {}), "start", START_KEYS)
    mud = None
    if "mud" in data:
        m = p.values(data["mud"], "mud", MUD_KEYS)
        for k in MUD_KEYS:
            if k not in m:
                raise p.fail(f"mud.{k}", "missing")
        mud = Mud(m["probability"], m["half_size_m"], m["yaw_slip"])
    errors = p.values(data.get("errors", {}), "errors", ERROR_KEYS)
    open_tables: dict[str, Table] = {}
    for key in ("sensors", "vehicle"):
        raw = data.get(key, {})
        if not isinstance(raw, Mapping):
            raise p.fail(key, f"must be a table, got {raw!r}")
        open_tables[key] = Table(tuple((str(k), p.value(v, f"{key}.{k}")) for k, v in raw.items()))
    scenario = p.values(data.get("scenario", {}), "scenario", SCENARIO_KEYS)
    return Distribution(
        name=name,
        route=Route(**route),
        start=Start(**start),
        scenario=Table(tuple(scenario.items())),
        sensors=open_tables["sensors"],
        vehicle=open_tables["vehicle"],
        mud=mud,
        errors=Errors(**errors),
        source=source,
    )


def without(dist: Distribution, *tables: str) -> Distribution:
    """The same distribution with [sensors] and/or [errors] emptied (ideal sensors, a perfect
    configuration). Every other part draws exactly the same values (sampler.py: one random
    stream per key), so the routes and starts stay those of the full distribution."""
    kw: dict[str, Any] = {}
    for t in tables:
        if t == "sensors":
            kw["sensors"] = Table(())
        elif t == "errors":
            kw["errors"] = Errors()
        else:
            raise ValueError(f"cannot empty {t!r} (only sensors, errors)")
    return replace(dist, **kw)
