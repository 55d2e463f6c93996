"""`altar acceptance`: appendix B over the real protocol against simulated robots (`make run`)."""

from __future__ import annotations

import argparse
import asyncio
import sys
from pathlib import Path
from typing import Any


def register(sub: Any) -> None:
    p = sub.add_parser(
        "acceptance",
        help="run the appendix B acceptance test against simulated robots and print table 8.1",
        description=(
            "Starts a simulated, time-scaled `altar robot` per test (acceptance-test1 and "
            "acceptance-test2 worlds), performs appendix B with a scripted MCC over TCP, and "
            "prints table 8.1 measured from the true trajectories: by default for the worksheets' "
            "helmsman and for `default` side by side (twice the time of one). Logs, figures, "
            "the worlds as run and the calibration files go to OUT/CONTROLLER/. Exits 0 when the "
            "tests ran, whatever the verdicts; 2 for a bad option or override."
        ),
    )
    p.add_argument(
        "--time-scale",
        type=float,
        default=5.0,
        metavar="N",
        help="robot clock speed-up (default 5; the emulators use pseudo-terminals)",
    )
    p.add_argument("--out", default="out", metavar="DIR", help="output folder (default out/)")
    p.add_argument(
        "--controller",
        metavar="NAME",
        help="run the tests for this guidance law only (default: helmsman and default)",
    )
    p.add_argument(
        "--override",
        metavar="FILE.toml",
        help="merge this file's [sensors] and [vehicle] (the truth) and [robot] (the robot's "
        "configuration) tables into both tests' scenarios, key by key, before starting the robots "
        "(e.g. [sensors] gps_clock_offset_s = 3600.3, [robot] gps_antenna_m = [-0.52, 0.32])",
    )
    p.set_defaults(func=run)


def _fail(message: str) -> int:
    print(f"altar acceptance: {message}", file=sys.stderr)
    return 2


def run(args: argparse.Namespace) -> int:
    if not 0 < args.time_scale <= 20:
        return _fail(f"--time-scale {args.time_scale} is not in (0, 20]")
    from altar.guidance.registry import make_controller
    from altar.mission.acceptance import DEFAULT_CONTROLLERS, run_acceptance, worlds
    from altar.mission.override import OverrideError
    from altar.sim.scenario import ScenarioError

    if args.controller is not None:
        try:
            make_controller(args.controller)
        except ValueError as e:
            return _fail(f"--controller: {e}")
    controllers = (args.controller,) if args.controller else DEFAULT_CONTROLLERS
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        return _fail(f"--out {out}: exists and is not a directory")
    # Every world is merged and validated before any robot starts.
    try:
        tests = worlds(Path(args.override) if args.override else None)
    except (OverrideError, ScenarioError) as e:
        return _fail(str(e))
    try:
        return asyncio.run(run_acceptance(out, args.time_scale, controllers, tests))
    except (OSError, RuntimeError, TimeoutError) as e:
        print(f"altar acceptance: the test could not run: {e}", file=sys.stderr)
        return 1
