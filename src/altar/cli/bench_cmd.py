"""`altar bench controllers`: the scenario × controller comparison table (and plots)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from altar.sim.scenario import (
    DISTRIBUTION_PREFIX,
    Scenario,
    ScenarioError,
    load_scenario,
    scenario_files,
)

#: The public scenarios, from the repository's scenarios/ directory when run from the tree.
DEFAULT_DIR = Path("scenarios")


def register(sub: Any) -> None:
    p = sub.add_parser(
        "bench",
        help="compare guidance laws on scenarios (metrics of simulation.md)",
        description="Benchmarks that measure behaviour in simulation (no timing).",
    )
    bsub = p.add_subparsers(dest="bench_command", metavar="BENCH", required=True)
    c = bsub.add_parser(
        "controllers",
        help="table scenario × controller: max/RMS cross-track, overshoot, stop, reversals, time",
        description=(
            "Run every controller (helmsman on its pass-through chain; pure_pursuit, stanley, rpp "
            "and default on the fusion estimate; default-raw on the pass-through) through the same "
            "world, limiters and failsafes, and print one row per scenario and controller. The "
            "time ratio is to the helmsman on the same route without [sensors]/[vehicle]."
        ),
    )
    c.add_argument(
        "--scenario",
        metavar="FILE",
        action="append",
        help="scenario TOML (repeatable; default: every scenarios/*.toml, else the built-in ones)",
    )
    c.add_argument(
        "--plot",
        metavar="DIR",
        help="write one PNG per scenario there (a row per law: its path and cross-track error)",
    )
    c.set_defaults(func=run_controllers)


def _scenarios(files: list[str] | None) -> list[Scenario]:
    if files:
        return [load_scenario(f) for f in files]
    if DEFAULT_DIR.is_dir() and scenario_files(DEFAULT_DIR):
        return [load_scenario(f) for f in scenario_files(DEFAULT_DIR)]
    from importlib import resources

    from altar.sim.scenario import builtin_scenario

    names = sorted(
        p.name.removesuffix(".toml")
        for p in resources.files("altar.sim").joinpath("scenarios").iterdir()
        if p.name.endswith(".toml") and not p.name.startswith(DISTRIBUTION_PREFIX)
    )
    return [builtin_scenario(n) for n in names]


def run_controllers(args: argparse.Namespace) -> int:
    from altar.cli.sim_cmd import plot_dir_problem

    if args.plot and (problem := plot_dir_problem("--plot", args.plot)):
        print(f"altar bench: {problem}", file=sys.stderr)
        return 2
    try:
        scenarios = _scenarios(args.scenario)
    except ScenarioError as e:
        print(f"altar bench: {e}", file=sys.stderr)
        return 2
    from altar.sim.compare import compare, format_table, write_plots

    rows = compare(scenarios)
    print(format_table(rows))
    if args.plot:
        try:
            paths = write_plots(rows, args.plot)
        except OSError as e:
            print(f"altar bench: --plot {args.plot}: {e.strerror or e}", file=sys.stderr)
            return 2
        for path in paths:
            print(f"wrote {path}")
    return 0
