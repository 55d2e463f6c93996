"""`make bench`: the controller comparison table on the public scenarios (no timing)."""

from __future__ import annotations

from pathlib import Path

from altar.sim.compare import compare, format_table
from altar.sim.scenario import load_scenario, scenario_files

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"


def main() -> None:
    scenarios = [load_scenario(p) for p in scenario_files(SCENARIOS)]
    print("## Guidance laws on the public scenarios (metrics from the true trajectory)")
    print(format_table(compare(scenarios)))


if __name__ == "__main__":
    main()
