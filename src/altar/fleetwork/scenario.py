"""Fleet scenarios (docs/fleet.md): a field scenario plus `[fleet]`, `[[robots]]` and robot-aimed
`[faults]` entries.

Everything else is an ordinary scenario (simulation.md), parsed by `parse_scenario` after the
fleet's tables are taken out: the same field, sensors, true vehicle and default `[robot]` for every
robot; each robot its own start, optional per-robot `[robot]` configuration and its own seed
(the scenario's seed + its index), so the robots' sensor noises differ.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from altar.fleet.supervisor import FleetParams
from altar.sim.scenario import (
    RobotSettings,
    Scenario,
    ScenarioError,
    StartPose,
    parse_scenario,
)

FLEET_KEYS = {"robots", "min_separation_m", "margin_m"}
ROBOT_KEYS = {"name", "start", "robot"}
#: Robot-aimed faults `altar fleet sim` applies (each entry names its robot).
FAULT_DEVICES = {
    # The robot stops for good at at_s (a failsafe trip: bumper, battery, a dead runtime).
    "robot": ("stop",),
    # Measurement level, as altar sim: nothing arrives from the device for for_s.
    "gps": ("silence",),
    "compass": ("silence",),
}
FAULT_KEYS = {"robot", "kind", "at_s", "for_s"}


@dataclass(frozen=True, slots=True)
class RobotFault:
    robot: str
    device: str
    kind: str
    at_s: float
    for_s: float = math.inf

    def active(self, t_s: float) -> bool:
        return self.at_s <= t_s < self.at_s + self.for_s


@dataclass(frozen=True, slots=True)
class FleetMember:
    name: str
    #: None: the supervisor's default start (the beginning of the robot's headland arc).
    start: StartPose | None
    robot: RobotSettings


@dataclass(frozen=True, slots=True)
class FleetScenario:
    base: Scenario
    members: tuple[FleetMember, ...]
    params: FleetParams
    faults: tuple[RobotFault, ...]

    def scenario_for(self, k: int, start: StartPose) -> Scenario:
        """Robot k's own scenario: its start, configuration and seed."""
        m = self.members[k]
        return replace(self.base, start=start, robot=m.robot, seed=self.base.seed + k)


def _fail(source: str, key: str, problem: str) -> ScenarioError:
    return ScenarioError(source, key, problem)


def _number(source: str, value: Any, key: str, low: float = 0.0, strict: bool = True) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise _fail(source, key, f"must be a finite number, got {value!r}")
    x = float(value)
    if (strict and x <= low) or (not strict and x < low):
        raise _fail(source, key, f"must be {'>' if strict else '≥'} {low:g}, got {value!r}")
    return x


def parse_fleet_scenario(data: Mapping[str, Any], source: str = "<scenario>") -> FleetScenario:
    """Validate a decoded fleet scenario (raises ScenarioError naming the key)."""
    if not isinstance(data, Mapping):
        raise _fail(source, "-", "must be a table")
    rest = {k: v for k, v in data.items() if k not in ("fleet", "robots", "faults")}
    if "field" not in rest:
        raise _fail(source, "field", "a fleet scenario needs [field] (docs/field.md)")
    has_fleet, has_robots = "fleet" in data, "robots" in data
    fleet = data.get("fleet", {})
    if not isinstance(fleet, Mapping):
        raise _fail(source, "fleet", f"must be a table, got {fleet!r}")
    for k in fleet:
        if k not in FLEET_KEYS:
            raise _fail(
                source, f"fleet.{k}", f"unknown key (allowed: {', '.join(sorted(FLEET_KEYS))})"
            )
    if not has_fleet and not has_robots:
        raise _fail(source, "fleet", "give [fleet] robots = N or [[robots]] entries")
    base = parse_scenario(rest, source)
    # A robot's own [robot] table starts from the scenario's.
    base_robot = base.robot
    members: list[FleetMember] = []
    if has_robots:
        raw = data["robots"]
        if not isinstance(raw, list) or not raw:
            raise _fail(source, "robots", f"must be a list of [[robots]] tables, got {raw!r}")
        if "robots" in fleet and fleet["robots"] != len(raw):
            raise _fail(
                source,
                "fleet.robots",
                f"says {fleet['robots']!r} but there are {len(raw)} [[robots]] entries",
            )
        for i, item in enumerate(raw):
            members.append(_member(source, item, i, base_robot))
        names = [m.name for m in members]
        dup = {n for n in names if names.count(n) > 1}
        if dup:
            raise _fail(source, "robots", f"names must differ, {sorted(dup)[0]!r} repeats")
    else:
        n = fleet.get("robots")
        if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= 64:
            raise _fail(source, "fleet.robots", f"must be an integer in [1, 64], got {n!r}")
        members = [FleetMember(f"r{k + 1}", None, base_robot) for k in range(n)]
    d = FleetParams()
    try:
        params = FleetParams(
            min_separation_m=_number(
                source, fleet.get("min_separation_m", d.min_separation_m), "fleet.min_separation_m"
            ),
            margin_m=_number(
                source, fleet.get("margin_m", d.margin_m), "fleet.margin_m", strict=False
            ),
        )
    except ValueError as e:
        raise _fail(source, "fleet", str(e)) from None
    faults = _faults(source, data.get("faults", {}), {m.name for m in members})
    return FleetScenario(base, tuple(members), params, faults)


def _member(source: str, item: Any, i: int, base_robot: RobotSettings) -> FleetMember:
    key = f"robots[{i}]"
    if not isinstance(item, Mapping):
        raise _fail(source, key, f"must be a table, got {item!r}")
    for k in item:
        if k not in ROBOT_KEYS:
            raise _fail(
                source, f"{key}.{k}", f"unknown key (allowed: {', '.join(sorted(ROBOT_KEYS))})"
            )
    name = item.get("name")
    if (
        not isinstance(name, str)
        or not name
        or not name.replace("-", "").replace("_", "").isalnum()
    ):
        raise _fail(
            source, f"{key}.name", f"must be a name of letters, digits, - and _, got {name!r}"
        )
    start = None
    if "start" in item:
        s = item["start"]
        if not isinstance(s, Mapping) or "x" not in s or "y" not in s:
            raise _fail(source, f"{key}.start", f"must be {{ x, y, heading_deg }}, got {s!r}")
        for k in s:
            if k not in ("x", "y", "heading_deg"):
                raise _fail(source, f"{key}.start.{k}", "unknown key (allowed: heading_deg, x, y)")
        start = StartPose(
            _number(source, s["x"], f"{key}.start.x", -math.inf),
            _number(source, s["y"], f"{key}.start.y", -math.inf),
            _number(source, s.get("heading_deg", 0.0), f"{key}.start.heading_deg", -math.inf),
        )
    robot = base_robot
    if "robot" in item:
        # The per-robot [robot] table, read by the scenario parser's own rules.
        probe = parse_scenario(
            {"waypoints": [[0.0, 0.0], [1.0, 0.0]], "robot": item["robot"]}, f"{source} {key}"
        )
        r = probe.robot
        robot = RobotSettings(
            r.gps_antenna_m if r.gps_antenna_m is not None else base_robot.gps_antenna_m,
            r.wheel_factor if r.wheel_factor is not None else base_robot.wheel_factor,
            r.estimator if r.estimator is not None else base_robot.estimator,
        )
    return FleetMember(name, start, robot)


def _faults(source: str, data: Any, names: set[str]) -> tuple[RobotFault, ...]:
    if not isinstance(data, Mapping):
        raise _fail(source, "faults", f"must be a table, got {data!r}")
    out: list[RobotFault] = []
    for device, entries in data.items():
        if device not in FAULT_DEVICES:
            raise _fail(
                source,
                f"faults.{device}",
                f"altar fleet sim applies only {', '.join(sorted(FAULT_DEVICES))} faults aimed "
                "at a robot",
            )
        if not isinstance(entries, list):
            raise _fail(source, f"faults.{device}", f"must be a list of tables, got {entries!r}")
        for i, e in enumerate(entries):
            key = f"faults.{device}[{i}]"
            if not isinstance(e, Mapping):
                raise _fail(source, key, f"must be a table, got {e!r}")
            for k in e:
                if k not in FAULT_KEYS:
                    raise _fail(
                        source,
                        f"{key}.{k}",
                        f"unknown key (allowed: {', '.join(sorted(FAULT_KEYS))})",
                    )
            robot = e.get("robot")
            if robot not in names:
                raise _fail(
                    source,
                    f"{key}.robot",
                    f"must name a robot ({', '.join(sorted(names))}), got {robot!r}",
                )
            kind = e.get("kind")
            if kind not in FAULT_DEVICES[device]:
                raise _fail(
                    source,
                    f"{key}.kind",
                    f"must be {' or '.join(FAULT_DEVICES[device])}, got {kind!r}",
                )
            if "at_s" not in e:
                raise _fail(source, f"{key}.at_s", "missing (when the fault begins, s)")
            at = _number(source, e["at_s"], f"{key}.at_s", 0.0, strict=False)
            if device == "robot":
                if "for_s" in e:
                    raise _fail(source, f"{key}.for_s", "a stop is for good: give no for_s")
                dur = math.inf
            else:
                if "for_s" not in e:
                    raise _fail(
                        source, f"{key}.for_s", "missing (how long the device is silent, s)"
                    )
                dur = _number(source, e["for_s"], f"{key}.for_s")
            out.append(RobotFault(str(robot), device, str(kind), at, dur))
    return tuple(out)


def load_fleet_scenario(path: str | Path) -> FleetScenario:
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as e:
        raise ScenarioError(str(p), "-", f"cannot read the file: {e.strerror or e}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(str(p), "-", f"not valid TOML: {e}") from None
    return parse_fleet_scenario(data, str(p))


__all__ = [
    "FleetMember",
    "FleetScenario",
    "RobotFault",
    "load_fleet_scenario",
    "parse_fleet_scenario",
]
