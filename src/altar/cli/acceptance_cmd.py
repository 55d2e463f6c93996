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
            "prints table 8.1 measured from the true trajectories. Figures and logs go to OUT. "
            "Exits 0 when the tests ran, whatever the verdicts."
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
        help="guidance law for both robots (default: the scenarios' own, the worksheets' helmsman)",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if not 0 < args.time_scale <= 20:
        print(
            f"altar acceptance: --time-scale {args.time_scale} is not in (0, 20]", file=sys.stderr
        )
        return 2
    from altar.runtime.acceptance import run_acceptance

    try:
        return asyncio.run(run_acceptance(Path(args.out), args.time_scale, args.controller))
    except (OSError, RuntimeError, TimeoutError) as e:
        print(f"altar acceptance: the test could not run: {e}", file=sys.stderr)
        return 1
