"""The `altar` command: one subcommand module per concern, registered below."""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

# Each module defines `register(subparsers)`, which adds its subcommand(s) and sets `func`
# (a callable taking the parsed namespace and returning the exit code).
COMMAND_MODULES: tuple[str, ...] = (
    "altar.cli.geo_cmd",
    "altar.cli.bench_cmd",
    "altar.cli.sim_cmd",
    "altar.cli.field_cmd",
    "altar.cli.fleet_cmd",
    "altar.cli.demo_cmd",
    "altar.cli.nmea_cmd",
    "altar.cli.calibrate_cmd",
    "altar.cli.mcc_cmd",
    "altar.cli.serve_fake_cmd",
    "altar.cli.keys_cmd",
    "altar.cli.netcalc_cmd",
    "altar.cli.robubox_cmd",
    "altar.cli.robot_cmd",
    "altar.cli.dashboard_cmd",
    "altar.cli.demo_web_cmd",
    "altar.cli.acceptance_cmd",
    "altar.cli.study_cmd",
    "altar.cli.log_cmd",
    "altar.cli.replay_cmd",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="altar",
        description="ALTAR: drive a skid-steering field robot along RTK-GPS waypoint lines.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    func = getattr(args, "func", None)
    if func is None:
        parser.print_help()
        return 2
    try:
        return int(func(args))
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:
        return 0


if __name__ == "__main__":
    sys.exit(main())
