"""The baselines' tuning sweep (docs/precision.md): `python -m bench.sweep_baselines`.

Each baseline starts from its published defaults scaled to this vehicle, then a small grid of its
key figures runs on every public scenario (fusion pose, the same limiters, each law's own speed
law); the chosen figures are those with the lowest worst-case settled max cross-track error (after
each segment's acquisition: max_xte_m floors at the 55 mm acquisition band for any law that cuts
corners, so it cannot tell them apart) among the runs that reach the route, acquire every segment
and never reverse a wheel. Not part of `make bench` (it takes about a minute and a half).
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from pathlib import Path

from altar.guidance.base import Controller
from altar.guidance.pure_pursuit import PurePursuit, PurePursuitParams
from altar.guidance.registry import ControllerFactory, register
from altar.guidance.rpp import RegulatedPurePursuit, RppParams
from altar.guidance.stanley import Stanley, StanleyParams
from altar.sim.metrics import score_scenario
from altar.sim.run import simulate
from altar.sim.scenario import load_scenario, scenario_files
from altar.vehicle.params import VehicleParams

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"


def _worst(factory: ControllerFactory) -> float:
    register("_sweep", factory)
    worst = 0.0
    for path in scenario_files(SCENARIOS):
        sc = load_scenario(path)
        r = simulate(sc, "_sweep", estimator="fusion", record_aims=False)
        m = score_scenario(r.trajectory, sc, safety_stop=r.stop_reason is not None).metrics
        settled = m["settled_max_xte_m"]
        if not m["reached"] or m["wheel_reversals"] or settled is None:
            return math.inf
        worst = max(worst, settled)
    return worst


def _pure_pursuit(t: float, lmin: float) -> ControllerFactory:
    def make(v: VehicleParams) -> Controller:
        p = PurePursuitParams.for_vehicle(v)
        return PurePursuit(dataclasses.replace(p, lookahead_time_s=t, min_lookahead_m=lmin))

    return make


def _stanley(k: float, steer_deg: float) -> ControllerFactory:
    def make(v: VehicleParams) -> Controller:
        p = StanleyParams.for_vehicle(v)
        return Stanley(dataclasses.replace(p, k_per_s=k, max_steer_rad=math.radians(steer_deg)))

    return make


def _rpp(t: float, lo: float, hi: float) -> ControllerFactory:
    def make(v: VehicleParams) -> Controller:
        p = dataclasses.replace(
            RppParams.for_vehicle(v),
            lookahead_time=t,
            min_lookahead_dist=lo,
            max_lookahead_dist=hi,
        )
        return RegulatedPurePursuit(p)

    return make


def main() -> None:
    # Each factory builds its law for the vehicle it is given (the simulated RobuROC4), with the
    # grid's figures replaced.
    grids: dict[str, list[tuple[str, ControllerFactory]]] = {
        "pure_pursuit": [
            (f"t={t} Lmin={lmin}", _pure_pursuit(t, lmin))
            for t, lmin in itertools.product((0.3, 0.5, 0.8, 1.2), (0.3, 0.6, 1.0, 1.5))
        ],
        "stanley": [
            (f"k={k} dmax={steer}", _stanley(k, steer))
            for k, steer in itertools.product((0.5, 1.0, 2.5, 5.0), (30.0, 45.0, 60.0))
        ],
        "rpp": [
            (f"t={t} L={lo}-{hi}", _rpp(t, lo, hi))
            for t, (lo, hi) in itertools.product(
                (0.5, 1.0, 1.5), ((0.3, 0.9), (0.6, 2.0), (1.0, 3.0), (1.5, 4.7))
            )
        ],
    }
    for name, grid in grids.items():
        results = sorted((_worst(f), label) for label, f in grid)
        for worst, label in results:
            print(f"{name:13s} {label:22s} worst settled max xte {worst * 1000:8.1f} mm")
        print(f"-> {name}: {results[0][1]}\n")


if __name__ == "__main__":
    main()
