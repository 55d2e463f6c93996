"""Fleet (docs/fleet.md): a team of robots on the real parcels of ../shared/fields/.

1. Field time for N = 1, 2, 4, 8 robots, full simulation (one world, N vehicles, N onboard chains,
   the supervisor), on the Iowa parcel's first cell with a 12 m implement (a hectare at 0.75 m is
   1.5 robot-hours: wide implements keep the bench to minutes). Ratio = time / the N = 1 run of
   the same command. Targets: ≤ 0.55 for 2, ≤ 0.30 for 4; min separation ≥ 2.5 m, contacts 0.
2. One of 3 robots stopped for good mid-field (at a third of the 3-robot field time), on the
   Iowa parcel's first cell (the run where the separation once fell to 2.18 m) and its second
   (whose plan covers 99.98 % at 12 m; the first cell's plan only 98.9 %, slivers at its oblique
   edges): coverage (target ≥ 99.5 %), separation, and the extra time against the 3-robot run
   without the failure.
3. The supervisor alone over an ideal team (kinematic: waypoints followed exactly at 2.5 m/s) on
   every parcel, N = 1, 2, 4, 8: time ratios and whether the field was finished.
4. Supervisor step time with 20 robots (ideal team, wall time per `Supervisor.step`), against the
   step time with 1 robot on the same field.
"""

from __future__ import annotations

import math
import statistics
import sys
import time
from pathlib import Path
from typing import Any

from altar.field.boundary import to_local
from altar.field.plan import PlanRequest, plan_field
from altar.fieldwork.files import read_field
from altar.fleet.path import advance_along
from altar.fleet.supervisor import RobotState, Supervisor
from altar.vehicle.params import ROBUROC4
from bench.table import print_table

FIELDS = Path(__file__).resolve().parent.parent.parent / "shared" / "fields"
if not FIELDS.exists():
    FIELDS = Path("/work/shared/fields")
SIM_FIELD = ("us_iowa_two_cells.geojson", 1, 12.0)
FAIL_FIELDS = [("us_iowa_two_cells.geojson", 1, 12.0), ("us_iowa_two_cells.geojson", 2, 12.0)]
IDEAL = [
    ("ee_field_130.wkt", None, 6.0),
    ("us_iowa_two_cells.geojson", 1, 12.0),
    ("us_iowa_two_cells.geojson", 2, 12.0),
]
TEAM_SIZES = (1, 2, 4, 8)


def _scenario(
    n: int, fault_at_s: float | None = None, where: tuple[str, int, float] = SIM_FIELD
) -> Any:
    from altar.fleetwork.scenario import parse_fleet_scenario

    name, part, width = where
    data: dict[str, Any] = {
        "name": f"bench-fleet-{n}",
        "duration_limit_s": 20000.0,
        "seed": 11,
        "field": {"file": str(FIELDS / name), "width_m": width, "part": part},
        "sensors": {"gps_noise_m": 0.01, "gps_latency_s": 0.05, "mag_noise_deg": 0.5},
        "vehicle": {"yaw_slip": 0.25},
    }
    if fault_at_s is None:
        data["fleet"] = {"robots": n}
    else:
        data["robots"] = [{"name": f"r{k + 1}"} for k in range(n)]
        data["faults"] = {"robot": [{"robot": "r2", "kind": "stop", "at_s": fault_at_s}]}
    return parse_fleet_scenario(data, "<bench>")


def _sim(
    n: int, fault_at_s: float | None = None, where: tuple[str, int, float] = SIM_FIELD
) -> dict[str, Any]:
    from altar.fleetwork.report import fleet_report
    from altar.fleetwork.run import simulate_fleet

    t0 = time.perf_counter()
    res = simulate_fleet(_scenario(n, fault_at_s, where))
    wall = time.perf_counter() - t0
    rep, _ = fleet_report(res)
    rep["wall_s"] = wall
    print(f"bench_fleet: {n} robot(s) simulated in {wall:.0f} s", file=sys.stderr)
    return rep


def field_time() -> float | None:
    rows = []
    base: float | None = None
    for n in TEAM_SIZES:
        rep = _sim(n)
        fl, f = rep["fleet"], rep["field"]
        t = fl["time_s"]
        if n == 1:
            base = t
        ratio = t / base if t is not None and base else math.nan
        sep = fl["min_separation_m"]
        rows.append(
            (
                n,
                math.nan if t is None else t,
                ratio,
                math.nan if sep is None else sep,
                fl["contacts"],
                fl["holds"],
                fl["hold_time_s"],
                100.0 * f["coverage_ratio"],
                rep["wall_s"],
            )
        )
    name, part, width = SIM_FIELD
    print_table(
        f"fleet field time, full simulation: {name} part {part}, {width:g} m implement "
        "(targets: ratio ≤ 0.55 for 2, ≤ 0.30 for 4; separation ≥ 2.5 m; contacts 0)",
        (
            "robots",
            "field time s",
            "ratio to 1",
            "min separation m",
            "contacts",
            "holds",
            "hold time s",
            "coverage %",
            "wall s",
        ),
        rows,
    )
    return base


def failure() -> None:
    rows = []
    for where in FAIL_FIELDS:
        name, part, width = where
        ok = _sim(3, None, where)
        t3 = ok["fleet"]["time_s"]
        at = (t3 or 3000.0) / 3.0
        bad = _sim(3, at, where)
        for label, rep in (("3 robots", ok), (f"r2 stops at {at:.0f} s", bad)):
            fl, f = rep["fleet"], rep["field"]
            t = fl["time_s"]
            rows.append(
                (
                    f"{name} part {part}, {width:g} m",
                    label,
                    math.nan if t is None else t,
                    (t - t3) if t is not None and t3 else math.nan,
                    (t / t3) if t is not None and t3 else math.nan,
                    100.0 * f["coverage_ratio"],
                    f["skipped_m2"],
                    fl["reassigned_rows"],
                    fl["dropped_m"],
                    fl["holds"],
                    fl["contacts"],
                    math.nan if fl["min_separation_m"] is None else fl["min_separation_m"],
                )
            )
    print_table(
        "one of 3 robots stopped for good mid-field (targets: coverage ≥ 99.5 %, separation ≥ "
        "2.5 m, contacts 0); extra time and ratio against the run without the failure",
        (
            "field",
            "run",
            "field time s",
            "extra s",
            "ratio to no failure",
            "coverage %",
            "skipped m²",
            "reassigned rows",
            "dropped m",
            "holds",
            "contacts",
            "min separation m",
        ),
        rows,
    )


class _Ideal:
    def __init__(self, start: tuple[float, float]) -> None:
        self.pos = start
        self.route: list[tuple[float, float]] = []
        self.cursor = 0
        self.v = 0.0

    def step(self, dt: float, speed: float) -> None:
        self.pos, self.cursor, moved = advance_along(self.pos, self.route, self.cursor, speed * dt)
        self.v = moved / dt


def _ideal_team(
    plan: Any, n: int, limit_s: float = 30000.0
) -> tuple[float | None, float, list[float]]:
    names = [f"r{k}" for k in range(n)]
    sup = Supervisor(plan, names, ROBUROC4)
    team = {nm: _Ideal(sup.default_start(k)) for k, nm in enumerate(names)}
    dt, t, min_sep = 0.5, 0.0, math.inf
    steps: list[float] = []
    while t < limit_s:
        states = {nm: RobotState(r.pos[0], r.pos[1], r.v) for nm, r in team.items()}
        t0 = time.perf_counter()
        cmds = sup.step(t, states)
        steps.append(time.perf_counter() - t0)
        for c in cmds:
            team[c.robot].route += list(c.append)
        if sup.finished:
            return t, min_sep, steps
        for r in team.values():
            r.step(dt, 2.5)
        ps = [r.pos for r in team.values()]
        for i in range(len(ps)):
            for j in range(i + 1, len(ps)):
                min_sep = min(min_sep, math.dist(ps[i], ps[j]))
        t += dt
    return None, min_sep, steps


def ideal() -> None:
    rows = []
    for name, part, width in IDEAL:
        plan = plan_field(
            to_local(read_field(FIELDS / name), part).polygon, PlanRequest(width), ROBUROC4
        )
        base: float | None = None
        for n in TEAM_SIZES:
            t, sep, _ = _ideal_team(plan, n)
            if n == 1:
                base = t
            label = name if part is None else f"{name} part {part}"
            rows.append(
                (
                    f"{label}, {width:g} m",
                    n,
                    math.nan if t is None else t,
                    t / base if t is not None and base else math.nan,
                    sep if n > 1 else math.nan,
                    "yes" if t is not None else "NO (stalled)",
                )
            )
    print_table(
        "supervisor over an ideal team (waypoints followed exactly at 2.5 m/s)",
        ("field", "robots", "field time s", "ratio to 1", "min separation m", "finished"),
        rows,
    )


def step_cost() -> None:
    name, part, width = IDEAL[2]
    plan = plan_field(
        to_local(read_field(FIELDS / name), part).polygon, PlanRequest(width), ROBUROC4
    )
    rows = []
    one: float | None = None
    for n in (1, 20):
        _, _, steps = _ideal_team(plan, n, limit_s=600.0)
        med = statistics.median(steps)
        p99 = sorted(steps)[int(0.99 * (len(steps) - 1))]
        if n == 1:
            one = med
        rows.append(
            (n, len(steps), 1e3 * med, 1e3 * p99, 1e3 * max(steps), med / one if one else math.nan)
        )
    print_table(
        f"supervisor step (wall time per Supervisor.step, first 600 s of {name} part {part} at "
        f"{width:g} m; the supervisor runs at 10 Hz)",
        ("robots", "steps", "median ms", "p99 ms", "max ms", "ratio to 1 robot"),
        rows,
    )


PARTS = {"step": step_cost, "ideal": ideal, "field_time": field_time, "failure": failure}


def main(parts: list[str] | None = None) -> None:
    """Every part, or those named (`python -m bench.bench_fleet failure ideal`)."""
    names = parts or list(PARTS)
    for k, name in enumerate(names):
        if k:
            print()
        PARTS[name]()


if __name__ == "__main__":
    bad = [a for a in sys.argv[1:] if a not in PARTS]
    if bad:
        sys.exit(f"bench_fleet: no part {bad[0]!r} (parts: {', '.join(PARTS)})")
    main(sys.argv[1:])
