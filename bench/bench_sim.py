"""Simulator speed (simulated s per wall s) and the controller's cost against a dynamics step."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from altar.estimation.measurements import Estimate
from altar.guidance import RouteView, make_controller
from altar.planning import Route
from altar.sim.metrics import score_scenario
from altar.sim.run import simulate
from altar.sim.scenario import builtin_scenario
from altar.vehicle import ROBUROC4, VehicleState, body_speeds, step, wheel_speeds
from bench.table import print_table, repeat

REPEATS = 5


def _sim_rate(log: bool) -> float:
    sc = builtin_scenario("seed-route-full")
    t0 = time.perf_counter()
    r = simulate(sc, "helmsman", record_aims=log)
    score_scenario(r.trajectory, sc, safety_stop=r.stop_reason is not None)
    if log:
        with tempfile.TemporaryDirectory() as d:
            r.trajectory.write_csv(Path(d) / "run.csv")
    return r.trajectory.t[-1] / (time.perf_counter() - t0)


def _per_call_us(fn, n: int = 20_000) -> float:
    t0 = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - t0) / n * 1e6


def main() -> None:
    rows = []
    for log in (False, True):
        lo, med, hi = repeat(lambda log=log: _sim_rate(log), REPEATS)
        rows.append(["seed-route-full, log " + ("on" if log else "off"), lo, med, hi])
    print_table(
        "altar sim speed: simulated seconds per wall second (goal ≥ 500× without logging)",
        ["run", "min", "median", "max"],
        rows,
    )

    route = Route()
    for p in [(0, 0), (20, 0), (20, 20)]:
        route.add(*p)
    view = RouteView(route.active_segment(), route.next_segment(), 1.0)
    est = Estimate(0.0, 5.0, 0.3, 0.1, 1.0, 0.0, 0.0, 0.0, 3, 12)
    state = VehicleState(0.0, 0.0, 0.0, 1.0, 1.2)
    kin = repeat(
        lambda: _per_call_us(lambda: body_speeds(*wheel_speeds(1.0, 0.5, 0.34), 0.34)), REPEATS
    )
    bare = repeat(lambda: _per_call_us(lambda: step(state, (1.0, 0.5), 0.01, ROBUROC4)), REPEATS)
    rows = [
        ["bare kinematic step, eq. 4.7–4.10 (baseline)", *kin, 1.0],
        ["vehicle model step (kinematics + 4.4 dynamics)", *bare, bare[1] / kin[1]],
    ]
    for name in ("helmsman", "default"):
        ctrl = make_controller(name)
        r = repeat(lambda ctrl=ctrl: _per_call_us(lambda: ctrl.step(0.0, est, view)), REPEATS)
        rows.append([f"controller step: {name}", *r, r[1] / kin[1]])
    print_table(
        "Controller step time (µs per call) against a bare kinematic step, same run",
        ["call", "min µs", "median µs", "max µs", "× baseline (median)"],
        rows,
    )
