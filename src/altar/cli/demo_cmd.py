"""`altar demo`: what `make run` runs — the worksheets' simulated runs, summarised."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from altar.cli import sim_cmd

DEMO_SCENARIOS = ("seed-route-full", "seed-route-half")


def register(sub: Any) -> None:
    p = sub.add_parser(
        "demo",
        help="simulate the worksheets' route at full and half speed (no hardware) and summarise",
    )
    p.add_argument("--plot", metavar="DIR", help="also write each run's figures under DIR/NAME/")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.plot and (problem := sim_cmd.plot_dir_problem("--plot", args.plot)):
        print(f"altar demo: {problem}", file=sys.stderr)
        return 2
    code = 0
    for name in DEMO_SCENARIOS:
        ns = argparse.Namespace(
            scenario=None,
            controller="helmsman",
            speed_scale=None,
            log=None,
            json=False,
            plot=f"{args.plot}/{name}" if args.plot else None,
            score_log=None,
            estimator=None,
        )
        code = max(code, _run_builtin(name, ns))
        print()
    return code


def _run_builtin(name: str, ns: argparse.Namespace) -> int:
    from importlib import resources

    ref = resources.files("altar.sim").joinpath("scenarios", f"{name}.toml")
    with resources.as_file(ref) as path:
        ns.scenario = str(path)
        return sim_cmd.run(ns)
