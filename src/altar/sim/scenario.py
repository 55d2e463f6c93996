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

from altar.sim.faults import FaultError, Faults, parse_faults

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
    #: The robot's clock minus GPS time (s): sentences carry true UTC, arrivals the robot's clock.
    gps_clock_offset_s: float = 0.0
    #: Each fix arrives a further uniform [0, j] s late, in order (a serial line is FIFO).
    gps_latency_jitter_s: float = 0.0
    #: (robot time s, step s): the robot's clock jumps by step at that time (an NTP step).
    gps_clock_steps: tuple[tuple[float, float], ...] = ()

    #: The receiver falls to RTK float this long after the last CRC-valid 1005 or MSM frame
    #: written to it; None: corrections assumed present (version 1).
    rtcm_timeout_s: float | None = None


@dataclass(frozen=True, slots=True)
class SlipPatch:
    """An ENU rectangle (mud) where the yaw slip differs."""

    x_m: Interval
    y_m: Interval
    yaw_slip: float

    def contains(self, x: float, y: float) -> bool:
        return self.x_m[0] <= x <= self.x_m[1] and self.y_m[0] <= y <= self.y_m[1]


@dataclass(frozen=True, slots=True)
class VehicleSettings:
    """[vehicle]: the true vehicle's deviations from the model."""

    yaw_slip: float = 0.0
    wheel_factor: float = 1.3
    #: World-frame creep (a side slope), ENU m/s; the odometry does not see it.
    drift_mps: tuple[float, float] = (0.0, 0.0)
    #: Later patches win.
    yaw_slip_patches: tuple[SlipPatch, ...] = ()

    def yaw_slip_at(self, x: float, y: float) -> float:
        for patch in reversed(self.yaw_slip_patches):
            if patch.contains(x, y):
                return patch.yaw_slip
        return self.yaw_slip


@dataclass(frozen=True, slots=True)
class RobotSettings:
    """[robot]: what the robot is configured with (its robot.toml); None = the true value."""

    gps_antenna_m: tuple[float, float] | None = None
    wheel_factor: float | None = None
    estimator: str | None = None


@dataclass(frozen=True, slots=True)
class StartPose:
    x_m: float
    y_m: float
    heading_deg: float  # CCW from east
    #: The vehicle already moves at this speed along its heading (m/s).
    v_mps: float = 0.0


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
    robot: RobotSettings = field(default_factory=RobotSettings)
    #: Auto begins with the route cursor on this segment (a resume mid-route).
    start_segment: int = 0
    source: str = "<scenario>"
    #: [field]: the field file's plan (altar.fieldwork.scenario.FieldRun), None without one.
    field_run: Any = field(default=None, compare=False, repr=False)
    #: [faults]: device faults on the robot clock (altar.sim.faults), none by default.
    faults: Faults = field(default_factory=Faults)

    @property
    def configured_antenna_m(self) -> tuple[float, float]:
        """The antenna position the robot was told (tape-measured)."""
        a = self.robot.gps_antenna_m
        return a if a is not None else self.sensors.gps_antenna_m

    @property
    def configured_wheel_factor(self) -> float:
        w = self.robot.wheel_factor
        return w if w is not None else self.vehicle.wheel_factor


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
    "robot",
    "start_segment",
    "faults",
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
        s = r.table(top["start"], "start", {"x", "y", "heading_deg", "v_mps"})
        start = StartPose(
            r.number(s.get("x", waypoints[0][0]), "start.x"),
            r.number(s.get("y", waypoints[0][1]), "start.y"),
            r.number(s.get("heading_deg", _facing(waypoints)), "start.heading_deg"),
            r.number(s.get("v_mps", 0.0), "start.v_mps", _nonneg, "≥ 0 (forwards only)"),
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
    start_segment = top.get("start_segment", 0)
    # Counted as the route and the metrics count them: waypoints closer than 0.1 m merged.
    from altar.sim.metrics import merged_waypoints

    segments = len(merged_waypoints(waypoints)) - 1
    if (
        isinstance(start_segment, bool)
        or not isinstance(start_segment, int)
        or not 0 <= start_segment < max(1, segments)
    ):
        raise r.fail(
            "start_segment",
            f"must be a segment index in [0, {max(0, segments - 1)}] (waypoints closer than "
            f"0.1 m are merged), got {start_segment!r}",
        )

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
        robot=_robot(r, top.get("robot", {})),
        start_segment=start_segment,
        source=source,
        field_run=field_run,
        faults=_faults(r, top.get("faults", {})),
    )


def _faults(r: _Reader, data: Any) -> Faults:
    try:
        return parse_faults(data)
    except FaultError as e:
        raise r.fail(e.key, e.problem) from None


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
        "gps_latency_jitter_s",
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
    if "gps_clock_offset_s" in s:
        kw["gps_clock_offset_s"] = r.number(s["gps_clock_offset_s"], "sensors.gps_clock_offset_s")
    if "gps_clock_steps" in s:
        raw = s["gps_clock_steps"]
        if not isinstance(raw, list):
            raise r.fail("sensors.gps_clock_steps", f"must be a list of [t, step], got {raw!r}")
        steps = [r.pair(item, f"sensors.gps_clock_steps[{i}]") for i, item in enumerate(raw)]
        for i, (t, _) in enumerate(steps):
            if t < 0.0:
                raise r.fail(f"sensors.gps_clock_steps[{i}]", f"time {t} is before the start")
        kw["gps_clock_steps"] = tuple(sorted(steps))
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
    if "rtcm_timeout_s" in s:
        where = "sensors.rtcm_timeout_s"
        kw["rtcm_timeout_s"] = r.number(s["rtcm_timeout_s"], where, _positive, "> 0")
    return SensorSettings(**{**_fields(d), **kw})


def _slip(x: float) -> bool:
    return 0 <= x < 1


def _vehicle(r: _Reader, data: Any) -> VehicleSettings:
    v = r.table(data, "vehicle", set(VehicleSettings.__dataclass_fields__))
    d = VehicleSettings()
    patches = []
    raw = v.get("yaw_slip_patches", [])
    if not isinstance(raw, list):
        raise r.fail("vehicle.yaw_slip_patches", f"must be a list of tables, got {raw!r}")
    for i, item in enumerate(raw):
        key = f"vehicle.yaw_slip_patches[{i}]"
        t = r.table(item, key, {"x", "y", "yaw_slip"})
        for k in ("x", "y", "yaw_slip"):
            if k not in t:
                raise r.fail(f"{key}.{k}", "missing")
        bounds = []
        for k in ("x", "y"):
            a, b = r.pair(t[k], f"{key}.{k}")
            if b < a:
                raise r.fail(f"{key}.{k}", f"end {b} is before start {a}")
            bounds.append((a, b))
        patches.append(
            SlipPatch(
                bounds[0], bounds[1], r.number(t["yaw_slip"], f"{key}.yaw_slip", _slip, "in [0, 1)")
            )
        )
    return VehicleSettings(
        yaw_slip=r.number(v.get("yaw_slip", d.yaw_slip), "vehicle.yaw_slip", _slip, "in [0, 1)"),
        wheel_factor=r.number(
            v.get("wheel_factor", d.wheel_factor), "vehicle.wheel_factor", _positive, "> 0"
        ),
        drift_mps=r.pair(v["drift_mps"], "vehicle.drift_mps") if "drift_mps" in v else d.drift_mps,
        yaw_slip_patches=tuple(patches),
    )


def _robot(r: _Reader, data: Any) -> RobotSettings:
    t = r.table(data, "robot", {"gps_antenna_m", "wheel_factor", "estimator"})
    estimator = t.get("estimator")
    # The estimators' own list; imported here, as it brings numpy (scenarios parse without).
    from altar.estimation.select import ESTIMATORS

    if estimator is not None and estimator not in ESTIMATORS:
        raise r.fail(
            "robot.estimator", f"must be one of {', '.join(ESTIMATORS)}, got {estimator!r}"
        )
    return RobotSettings(
        gps_antenna_m=r.pair(t["gps_antenna_m"], "robot.gps_antenna_m")
        if "gps_antenna_m" in t
        else None,
        wheel_factor=r.number(t["wheel_factor"], "robot.wheel_factor", _positive, "> 0")
        if "wheel_factor" in t
        else None,
        estimator=estimator,
    )


def _fields(obj: Any) -> dict[str, Any]:
    return {k: getattr(obj, k) for k in obj.__dataclass_fields__}


#: Study distributions (altar study) live beside the scenarios but are not scenarios.
DISTRIBUTION_PREFIX = "study-"


def scenario_files(directory: str | Path) -> list[Path]:
    """The scenario files of a directory, sorted, without the study distributions in it."""
    return [
        p
        for p in sorted(Path(directory).glob("*.toml"))
        if not p.name.startswith(DISTRIBUTION_PREFIX)
    ]


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file (raises ScenarioError naming the file)."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as e:
        raise ScenarioError(str(p), "-", f"cannot read the file: {e.strerror or e}") from None
    except UnicodeDecodeError as e:
        raise ScenarioError(str(p), "-", f"not UTF-8 text (byte {e.start})") from None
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
