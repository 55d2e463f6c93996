"""Scenario files (TOML) of simulation.md: parsed strictly into frozen parameters.

Unknown keys are errors naming the key, so a typo never silently becomes an ideal sensor.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

Interval = tuple[float, float]

DEFAULT_ORIGIN = (57.0147, 9.9860)


class ScenarioError(ValueError):
    """A bad scenario: names the file, the key and the problem in one line."""

    def __init__(self, source: str, key: str, problem: str) -> None:
        super().__init__(f"{source}: {key}: {problem}")
        self.source = source
        self.key = key
        self.problem = problem


@dataclass(frozen=True, slots=True)
class Degauss:
    """The OS5000's periodic degauss: a half-sine heading deviation per event."""

    period_s: float = 3.0
    duration_s: float = 0.2
    amplitude_deg: float = 12.0


@dataclass(frozen=True, slots=True)
class SensorSettings:
    """[sensors]: every figure absent = an ideal sensor at 20 Hz."""

    gps_rate_hz: float = 20.0
    gps_noise_m: float = 0.0
    rtk_base_m: float = 0.0
    gps_antenna_m: tuple[float, float] = (0.0, 0.0)
    gps_latency_s: float = 0.0
    gps_outages: tuple[Interval, ...] = ()
    rtk_float: tuple[Interval, ...] = ()
    mag_rate_hz: float = 20.0
    mag_noise_deg: float = 0.0
    mag_bias_deg: float = 0.0
    mag_mount_deg: float = 0.0
    degauss: Degauss | None = None
    mag_outages: tuple[Interval, ...] = ()
    odo_noise_mps: float = 0.0


@dataclass(frozen=True, slots=True)
class VehicleSettings:
    """[vehicle]: the true vehicle's deviations from the model."""

    yaw_slip: float = 0.0
    wheel_factor: float = 1.3


@dataclass(frozen=True, slots=True)
class StartPose:
    x_m: float
    y_m: float
    heading_deg: float  # CCW from east


@dataclass(frozen=True, slots=True)
class Scenario:
    name: str
    origin: tuple[float, float]  # lat, lon degrees
    waypoints: tuple[tuple[float, float], ...]  # local ENU metres
    start: StartPose
    speed_scale: float = 1.0
    controller: str = "default"
    duration_limit_s: float = 300.0
    seed: int = 1
    sensors: SensorSettings = field(default_factory=SensorSettings)
    vehicle: VehicleSettings = field(default_factory=VehicleSettings)
    source: str = "<scenario>"
    #: [field]: the field file's plan (altar.fieldwork.scenario.FieldRun), None without one.
    field_run: Any = field(default=None, compare=False, repr=False)


_TOP_KEYS = {
    "field",
    "name",
    "origin",
    "waypoints",
    "waypoints_geo",
    "start",
    "speed_scale",
    "controller",
    "duration_limit_s",
    "seed",
    "sensors",
    "vehicle",
}


class _Reader:
    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, key: str, problem: str) -> ScenarioError:
        return ScenarioError(self.source, key, problem)

    def table(self, data: Any, key: str, allowed: set[str]) -> Mapping[str, Any]:
        if not isinstance(data, Mapping):
            raise self.fail(key, f"must be a table, got {data!r}")
        for k in data:
            if k not in allowed:
                name = f"{key}.{k}" if key else k
                raise self.fail(name, f"unknown key (allowed: {', '.join(sorted(allowed))})")
        return data

    def number(
        self, value: Any, key: str, check: Callable[[float], bool] | None = None, what: str = ""
    ) -> float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.fail(key, f"must be a number, got {value!r}")
        x = float(value)
        if not math.isfinite(x):
            raise self.fail(key, f"must be finite, got {value!r}")
        if check is not None and not check(x):
            raise self.fail(key, f"must be {what}, got {value!r}")
        return x

    def pair(self, value: Any, key: str) -> tuple[float, float]:
        if not isinstance(value, list | tuple) or len(value) != 2:
            raise self.fail(key, f"must be a pair of numbers, got {value!r}")
        return self.number(value[0], f"{key}[0]"), self.number(value[1], f"{key}[1]")

    def intervals(self, value: Any, key: str) -> tuple[Interval, ...]:
        if not isinstance(value, list):
            raise self.fail(key, f"must be a list of [start, end] pairs, got {value!r}")
        out = []
        for i, item in enumerate(value):
            a, b = self.pair(item, f"{key}[{i}]")
            if b < a:
                raise self.fail(f"{key}[{i}]", f"end {b} is before start {a}")
            out.append((a, b))
        return tuple(out)


def _nonneg(x: float) -> bool:
    return x >= 0.0


def _positive(x: float) -> bool:
    return x > 0.0


def parse_scenario(data: Mapping[str, Any], source: str = "<scenario>") -> Scenario:
    """Validate a decoded TOML document into a Scenario (raises ScenarioError)."""
    from altar.geo import GeoError, LocalFrame  # the geodesy is only needed for waypoints_geo

    r = _Reader(source)
    top = r.table(data, "", _TOP_KEYS)
    name = top.get("name", Path(source).stem)
    if not isinstance(name, str):
        raise r.fail("name", f"must be a string, got {name!r}")

    origin: tuple[float, float] | None = None
    if "origin" in top:
        o = r.table(top["origin"], "origin", {"lat", "lon"})
        if "lat" not in o or "lon" not in o:
            raise r.fail("origin", "needs both lat and lon")
        origin = (
            r.number(o["lat"], "origin.lat", lambda v: -80 <= v <= 84, "in [-80, 84]"),
            r.number(o["lon"], "origin.lon", lambda v: -180 <= v <= 180, "in [-180, 180]"),
        )

    field_run = None
    if "field" in top:
        field_run, waypoints, origin = _field(r, top, origin)
    elif ("waypoints" in top) == ("waypoints_geo" in top):
        raise r.fail("waypoints", "give exactly one of waypoints (ENU m) or waypoints_geo")
    elif "waypoints" in top:
        raw = top["waypoints"]
        if not isinstance(raw, list) or len(raw) < 2:
            raise r.fail("waypoints", f"must be a list of at least two [x, y] pairs, got {raw!r}")
        waypoints = tuple(r.pair(p, f"waypoints[{i}]") for i, p in enumerate(raw))
        if origin is None:
            origin = DEFAULT_ORIGIN
    else:
        raw = top["waypoints_geo"]
        if not isinstance(raw, list) or len(raw) < 2:
            raise r.fail("waypoints_geo", f"must be a list of at least two [lat, lon], got {raw!r}")
        geo = [r.pair(p, f"waypoints_geo[{i}]") for i, p in enumerate(raw)]
        if origin is None:
            origin = geo[0]
        try:
            frame = LocalFrame.at(*origin)
            waypoints = tuple(frame.to_local(lat, lon) for lat, lon in geo)
        except GeoError as e:
            raise r.fail("waypoints_geo", str(e)) from None

    if "start" in top:
        s = r.table(top["start"], "start", {"x", "y", "heading_deg"})
        start = StartPose(
            r.number(s.get("x", waypoints[0][0]), "start.x"),
            r.number(s.get("y", waypoints[0][1]), "start.y"),
            r.number(s.get("heading_deg", _facing(waypoints)), "start.heading_deg"),
        )
    else:
        start = StartPose(waypoints[0][0], waypoints[0][1], _facing(waypoints))

    speed_scale = r.number(
        top.get("speed_scale", 1.0), "speed_scale", lambda v: 0 < v <= 1, "in (0, 1]"
    )
    controller = top.get("controller", "default")
    if not isinstance(controller, str) or not controller:
        raise r.fail("controller", f"must be a controller name, got {controller!r}")
    duration = r.number(top.get("duration_limit_s", 300.0), "duration_limit_s", _positive, "> 0")
    seed = top.get("seed", 1)
    if isinstance(seed, bool) or not isinstance(seed, int):
        raise r.fail("seed", f"must be an integer, got {seed!r}")

    return Scenario(
        name=name,
        origin=origin,
        waypoints=waypoints,
        start=start,
        speed_scale=speed_scale,
        controller=controller,
        duration_limit_s=duration,
        seed=seed,
        sensors=_sensors(r, top.get("sensors", {})),
        vehicle=_vehicle(r, top.get("vehicle", {})),
        source=source,
        field_run=field_run,
    )


def _field(
    r: _Reader, top: Mapping[str, Any], origin: tuple[float, float] | None
) -> tuple[Any, tuple[tuple[float, float], ...], tuple[float, float]]:
    """[field]: waypoints planned from a field file; origin defaults to its first vertex."""
    from altar.fieldwork.scenario import FieldTableError, parse_field_table

    if "waypoints" in top or "waypoints_geo" in top:
        raise r.fail("waypoints", "a scenario with [field] plans its waypoints; give neither")
    scale = top.get("speed_scale", 1.0)
    try:
        run = parse_field_table(
            top["field"], r.source, origin, scale if isinstance(scale, int | float) else 1.0
        )
    except FieldTableError as e:
        raise r.fail(e.key, e.problem) from None
    return run, run.plan.waypoints, run.origin


def _facing(waypoints: tuple[tuple[float, float], ...]) -> float:
    (x0, y0), (x1, y1) = waypoints[0], waypoints[1]
    return math.degrees(math.atan2(y1 - y0, x1 - x0))


def _sensors(r: _Reader, data: Any) -> SensorSettings:
    names = set(SensorSettings.__dataclass_fields__)
    s = r.table(data, "sensors", names)
    d = SensorSettings()
    kw: dict[str, Any] = {}
    rates = ("gps_rate_hz", "mag_rate_hz")
    for key in rates:
        if key in s:
            kw[key] = r.number(s[key], f"sensors.{key}", lambda v: 0 < v <= 100, "in (0, 100]")
    for key in (
        "gps_noise_m",
        "rtk_base_m",
        "gps_latency_s",
        "mag_noise_deg",
        "odo_noise_mps",
    ):
        if key in s:
            kw[key] = r.number(s[key], f"sensors.{key}", _nonneg, "≥ 0")
    for key in ("mag_bias_deg", "mag_mount_deg"):
        if key in s:
            kw[key] = r.number(s[key], f"sensors.{key}", lambda v: abs(v) <= 180, "in [-180, 180]")
    if "gps_antenna_m" in s:
        kw["gps_antenna_m"] = r.pair(s["gps_antenna_m"], "sensors.gps_antenna_m")
    for key in ("gps_outages", "rtk_float", "mag_outages"):
        if key in s:
            kw[key] = r.intervals(s[key], f"sensors.{key}")
    if "degauss" in s:
        g = r.table(s["degauss"], "sensors.degauss", {"period_s", "duration_s", "amplitude_deg"})
        dg = Degauss()
        period = r.number(
            g.get("period_s", dg.period_s), "sensors.degauss.period_s", _positive, "> 0"
        )
        duration = r.number(
            g.get("duration_s", dg.duration_s), "sensors.degauss.duration_s", _positive, "> 0"
        )
        if duration > period:
            raise r.fail("sensors.degauss.duration_s", f"{duration} is longer than period {period}")
        amplitude = r.number(
            g.get("amplitude_deg", dg.amplitude_deg), "sensors.degauss.amplitude_deg"
        )
        kw["degauss"] = Degauss(period, duration, amplitude)
    return SensorSettings(**{**_fields(d), **kw})


def _vehicle(r: _Reader, data: Any) -> VehicleSettings:
    v = r.table(data, "vehicle", set(VehicleSettings.__dataclass_fields__))
    d = VehicleSettings()
    return VehicleSettings(
        yaw_slip=r.number(
            v.get("yaw_slip", d.yaw_slip), "vehicle.yaw_slip", lambda x: 0 <= x < 1, "in [0, 1)"
        ),
        wheel_factor=r.number(
            v.get("wheel_factor", d.wheel_factor), "vehicle.wheel_factor", _positive, "> 0"
        ),
    )


def _fields(obj: Any) -> dict[str, Any]:
    return {k: getattr(obj, k) for k in obj.__dataclass_fields__}


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file (raises ScenarioError naming the file)."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as e:
        raise ScenarioError(str(p), "-", f"cannot read the file: {e.strerror or e}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(str(p), "-", f"not valid TOML: {e}") from None
    return parse_scenario(data, str(p))


def builtin_scenario(name: str) -> Scenario:
    """One of the scenarios embedded in the package (altar/sim/scenarios/NAME.toml)."""
    from importlib import resources

    ref = resources.files("altar.sim").joinpath("scenarios", f"{name}.toml")
    return parse_scenario(tomllib.loads(ref.read_text(encoding="utf-8")), f"<builtin {name}>")
