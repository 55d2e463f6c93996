"""`make bench`: what a wrong configuration or clock costs the default law (docs/precision.md).

`seed-route-field` with one error at a time in the robot's configuration ([robot]) or its clock
([sensors] truth keys); everything else as the public scenario has it.
"""

from __future__ import annotations

import copy
import tomllib
from pathlib import Path
from typing import Any

from altar.sim.metrics import score_scenario
from altar.sim.run import simulate
from altar.sim.scenario import parse_scenario
from bench.table import print_table

SCENARIO = Path(__file__).resolve().parent.parent / "scenarios" / "seed-route-field.toml"


def cases(base: dict[str, Any]) -> list[tuple[str, dict[str, dict[str, Any]]]]:
    ax, ay = base["sensors"]["gps_antenna_m"]
    out: list[tuple[str, dict[str, dict[str, Any]]]] = [("none (configured = truth)", {})]
    for cm in (1, 2, 5):
        e = cm / 100.0
        out.append(
            (f"antenna told {cm} cm off (x and y)", {"robot": {"gps_antenna_m": [ax + e, ay + e]}})
        )
    for off in (0.03, -2.5, 3600.7, -7200.7):
        out.append(
            (f"robot clock {off:+g} s off GPS time", {"sensors": {"gps_clock_offset_s": off}})
        )
    for j in (0.02, 0.04, 0.1):
        out.append(
            (f"latency jitter up to {j * 1000:.0f} ms", {"sensors": {"gps_latency_jitter_s": j}})
        )
    out.append(
        ("robot clock steps +0.8 s at 20 s", {"sensors": {"gps_clock_steps": [[20.0, 0.8]]}})
    )
    out.append(
        (
            "wheel factor told 1.3, truly 1.339 (3 %)",
            {"vehicle": {"wheel_factor": 1.339}, "robot": {"wheel_factor": 1.3}},
        )
    )
    return out


def _mm(x: float | None) -> str:
    return "null" if x is None else f"{x * 1000:.1f}"


def main() -> None:
    base = tomllib.loads(SCENARIO.read_text(encoding="utf-8"))
    rows = []
    for label, mod in cases(base):
        data = copy.deepcopy(base)
        for table, keys in mod.items():
            data.setdefault(table, {}).update(keys)
        sc = parse_scenario(data, str(SCENARIO))
        r = simulate(sc, "default", record_aims=False)
        m = score_scenario(r.trajectory, sc, safety_stop=r.stop_reason is not None).metrics
        rows.append(
            [
                label,
                _mm(m["settled_max_xte_m"]),
                _mm(m["settled_rms_xte_m"]),
                _mm(m["max_xte_m"]),
                _mm(m["stop_error_m"]),
                f"{m['route_time_s']:.2f}" if m["route_time_s"] is not None else "null",
                "yes" if m["reached"] else "NO",
            ]
        )
    print_table(
        "Sensitivity of default on seed-route-field to configuration and clock errors",
        [
            "configuration / clock error",
            "settled max mm",
            "settled RMS mm",
            "max after acquisition mm",
            "stop error mm",
            "route time s",
            "reached",
        ],
        rows,
    )


if __name__ == "__main__":
    main()
