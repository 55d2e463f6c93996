"""Each failsafe's reaction time and stopping distance at full speed (docs/safety.md's table)."""

from __future__ import annotations

from altar.sim.failsafe_figures import FAULTS, braking_distance_m, measure
from bench.table import print_table


def main() -> None:
    rows = []
    for fault, what in FAULTS.items():
        r = measure(fault)
        rows.append(
            [
                what,
                "no stop" if r.reaction_s is None else f"{r.reaction_s:.2f}",
                "–" if r.stop_distance_m is None else f"{r.stop_distance_m:.2f}",
                " ".join(f"0x{c:02x}" for c in r.codes) or "–",
            ]
        )
    print_table(
        f"Failsafes at full speed (2.59 m/s; pure braking {braking_distance_m(2.59):.2f} m)",
        ["fault", "reaction s", "stopping distance m", "system errors"],
        rows,
    )


if __name__ == "__main__":
    main()
