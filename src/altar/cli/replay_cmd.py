"""`altar replay`: rerun the onboard chain on a recording's inputs and compare its commands."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any


def register(sub: Any) -> None:
    p = sub.add_parser(
        "replay",
        help="rerun the onboard chain on a recording and compare its commands bit for bit",
        description=(
            "Feed the recorded inputs of the onboard chain (measurements with their arrival "
            "times, MCC commands, dead-man and link-loss trips, each step's time) into a fresh "
            "chain built from the recorded configuration, and compare each cycle's (v, ω) bit "
            "patterns with the recorded commands. With --controller or --config the replay is "
            "an OPEN-LOOP what-if: the measurements still come from the recorded law's motion."
        ),
    )
    p.add_argument("file", nargs="+", metavar="FILE.mcap", help="recording (several: in order)")
    p.add_argument("--controller", metavar="NAME", help="replay with another guidance law")
    p.add_argument(
        "--config",
        metavar="FILE",
        help="robot.toml whose controller, limits and failsafes replace the recorded ones",
    )
    p.add_argument(
        "--reference",
        metavar="FILE.mcap",
        help="compare with this recording's commands (for a file stripped of its own)",
    )
    p.add_argument(
        "--json",
        action="store_true",
        help='print {"cycles", "identical", "max_diff_v_mps", "max_diff_omega_radps"}',
    )
    p.set_defaults(func=run)


def _fail(message: str) -> int:
    print(f"altar replay: {message}", file=sys.stderr)
    return 2


def run(args: argparse.Namespace) -> int:
    from altar.recorder.reader import LogError, read_log
    from altar.recorder.replay import recorded_setup, replay, setup_from_robot_config

    try:
        log = read_log([Path(f) for f in args.file])
        reference = read_log(Path(args.reference)) if args.reference else None
        setup = None
        if args.config:
            setup = setup_from_robot_config(Path(args.config), recorded_setup(log))
        report = replay(log, reference=reference, controller=args.controller, setup=setup)
    except LogError as e:
        return _fail(str(e))
    except ValueError as e:  # an unknown controller, a bad robot.toml
        return _fail(str(e))
    if args.json:
        print(json.dumps(report.as_json()))
        return 0
    kind = "what-if (open loop)" if report.what_if else "same configuration"
    print(f"{', '.join(args.file)}: {kind}")
    print(f"  {report.identical} of {report.cycles} cycles identical bit for bit")
    if report.first_difference_t_s is not None:
        print(
            f"  first difference at t = {report.first_difference_t_s:.3f} s; largest "
            f"|Δv| {report.max_diff_v_mps:.6g} m/s, |Δω| {report.max_diff_omega_radps:.6g} rad/s"
        )
    return 0
