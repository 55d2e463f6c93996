"""The baselines' tuning sweep (docs/precision.md): `python -m bench.sweep_baselines`.

Each baseline starts from its published defaults scaled to this vehicle, then a small grid of its
key figures runs on every public scenario (fusion pose, the same limiters); the chosen figures are
those with the lowest worst-case max cross-track error among the runs that reach the route with
no wheel reversal. Not part of `make bench` (it takes about a minute).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from pathlib import Path

from altar.guidance.base import Controller
from altar.guidance.pure_pursuit import PurePursuit, PurePursuitParams
from altar.guidance.registry import register
from altar.guidance.rpp import RegulatedPurePursuit, RppParams
from altar.guidance.stanley import Stanley, StanleyParams
from altar.sim.metrics import score
from altar.sim.run import simulate
from altar.sim.scenario import load_scenario

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"


def _worst(factory: Callable[[], Controller]) -> float:
    register("_sweep", factory)
    worst = 0.0
    for path in sorted(SCENARIOS.glob("*.toml")):
        sc = load_scenario(path)
        r = simulate(sc, "_sweep", estimator="fusion", record_aims=False)
        m = score(r.trajectory, sc.waypoints, sc.duration_limit_s).metrics
        if not m["reached"] or m["wheel_reversals"]:
            return math.inf
        worst = max(worst, m["max_xte_m"])
    return worst


def main() -> None:
    grids: dict[str, list[tuple[str, Callable[[], Controller]]]] = {
        "pure_pursuit": [],
        "stanley": [],
        "rpp": [],
    }
    for t, lmin in itertools.product((0.3, 0.5, 0.8, 1.2), (0.3, 0.6, 1.0, 1.5)):
        pp = PurePursuitParams(lookahead_time_s=t, min_lookahead_m=lmin)
        grids["pure_pursuit"].append((f"t={t} Lmin={lmin}", lambda pp=pp: PurePursuit(pp)))
    for k, steer in itertools.product((0.5, 1.0, 2.5, 5.0), (30.0, 45.0, 60.0)):
        sp = StanleyParams(k_per_s=k, max_steer_rad=math.radians(steer))
        grids["stanley"].append((f"k={k} dmax={steer}", lambda sp=sp: Stanley(sp)))
    for t, (lo, hi) in itertools.product(
        (0.5, 1.0, 1.5), ((0.3, 0.9), (0.6, 2.0), (1.0, 3.0), (1.5, 4.7))
    ):
        rp = RppParams(lookahead_time=t, min_lookahead_dist=lo, max_lookahead_dist=hi)
        grids["rpp"].append((f"t={t} L={lo}-{hi}", lambda rp=rp: RegulatedPurePursuit(rp)))
    for name, grid in grids.items():
        results = sorted((_worst(f), label) for label, f in grid)
        for worst, label in results:
            print(f"{name:13s} {label:22s} worst max xte {worst * 1000:8.1f} mm")
        print(f"-> {name}: {results[0][1]}\n")


if __name__ == "__main__":
    main()
