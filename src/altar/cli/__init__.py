"""The `altar` command: one subcommand module per concern, registered below."""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Sequence
from typing import IO, Any, NoReturn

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
    "altar.cli.world_cmd",
    "altar.cli.dashboard_cmd",
    "altar.cli.demo_web_cmd",
    "altar.cli.acceptance_cmd",
    "altar.cli.study_cmd",
    "altar.cli.log_cmd",
    "altar.cli.replay_cmd",
)


class Parser(argparse.ArgumentParser):
    """Usage errors as one line naming the bad value, plus where help is; exit 2.

    argparse's own error() prints the whole usage first, a dozen lines for `altar robot`, which
    buries the one line that matters. Subparsers inherit this class (add_subparsers's default).
    """

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: {message}\n(`{self.prog} --help` lists the options)\n")


class OutputClosed(Exception):
    """Standard output went away (`altar … | head`). Not an OSError on purpose: the commands'
    `except OSError` around their own files and sockets must not take it for one of theirs."""


class _GuardedStdout:
    """sys.stdout whose BrokenPipeError becomes OutputClosed (see there)."""

    def __init__(self, stream: IO[str]) -> None:
        self._stream = stream

    def write(self, text: str) -> int:
        try:
            return self._stream.write(text)
        except BrokenPipeError:
            raise OutputClosed from None

    def flush(self) -> None:
        try:
            self._stream.flush()
        except BrokenPipeError:
            raise OutputClosed from None

    def __getattr__(self, name: str) -> Any:
        return getattr(self._stream, name)


def _silence(stream: IO[str]) -> None:
    """The Python docs' SIGPIPE recipe: point the stream's descriptor at /dev/null, so the
    interpreter's last flush at exit does not raise BrokenPipeError again (SIGPIPE itself stays
    ignored: a socket closed by its peer must not kill a robot)."""
    try:
        fd = stream.fileno()
    except (OSError, ValueError, AttributeError):
        return  # no descriptor (a captured stream): nothing will flush to a pipe at exit
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, fd)
    os.close(devnull)


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(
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
    stdout = sys.stdout
    sys.stdout = _GuardedStdout(stdout)
    try:
        code = int(func(args))
        sys.stdout.flush()  # inside the try: a closed pipe shows here, not at exit
        return code
    except KeyboardInterrupt:
        return 130
    except OutputClosed:
        # The reader of our output is gone (`| head`): not an error to report, but the output
        # is cut short, so not success either (1, as Python's own EPIPE exit).
        _silence(stdout)
        return 1
    except BrokenPipeError as e:  # a pipe or socket of the command's own, not stdout
        print(f"altar: {e.strerror or e}", file=sys.stderr)
        return 1
    finally:
        sys.stdout = stdout


if __name__ == "__main__":
    sys.exit(main())
