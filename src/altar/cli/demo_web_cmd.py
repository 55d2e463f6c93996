"""`altar demo-web` (`make dashboard`): a simulated robot and the dashboard, with one command
(`--robots N`: N in-memory robots side by side and the dashboard's fleet view)."""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import ctypes
import re
import signal
import sys
from typing import Any

from altar.cli.argtypes import positive_float, positive_int
from altar.cli.dashboard_cmd import DEFAULT_LISTEN

_PR_SET_PDEATHSIG = 1  # from <linux/prctl.h>
#: How long the simulated robot may take to open its MCC port.
ROBOT_START_TIMEOUT_S = 60.0
#: `--robots N`: at most this many, standing this far apart (m) along x, all facing north.
MAX_DEMO_ROBOTS = 8
DEMO_SPACING_M = 6.0
_READY = {
    "robot": re.compile(r"MCC port open on (\S+):(\d+)"),
    "serve-fake": re.compile(r"listening on (\S+):(\d+)"),
}


def register(sub: Any) -> None:
    p = sub.add_parser(
        "demo-web",
        help="start a simulated robot and the web dashboard, and print the page's URL",
        description=(
            "Starts `altar robot --calibrated` (the onboard runtime on a simulated world, on a "
            "free local port) and `altar dashboard` connected to it, then prints the URL to open. "
            "Click the map to add waypoints, press Auto, or hold the arrow keys to drive. "
            "With --fake, or when the simulated robot cannot start (and no --scenario was asked "
            "for), the in-memory robot of `altar serve-fake` stands in. With --robots N, N "
            "in-memory robots stand side by side and the page is the fleet view. Ctrl-C stops "
            "them all."
        ),
    )
    p.add_argument(
        "--listen",
        default=DEFAULT_LISTEN,
        metavar="HOST:PORT",
        help=f"where the page is served (default {DEFAULT_LISTEN}; port 0 = any free)",
    )
    p.add_argument("--fake", action="store_true", help="use the in-memory robot (serve-fake)")
    p.add_argument(
        "--robots",
        type=positive_int,
        default=1,
        metavar="N",
        help=f"start N in-memory robots (serve-fake, 1–{MAX_DEMO_ROBOTS}) named r1…rN, "
        f"{DEMO_SPACING_M:g} m apart, and the dashboard's fleet view (default 1)",
    )
    p.add_argument(
        "--scenario",
        metavar="FILE",
        help="scenario file for the simulated robot (checked first; never replaced by --fake's)",
    )
    p.add_argument(
        "--time-scale",
        type=positive_float,
        default=1.0,
        metavar="N",
        help="run the robot's clock N× faster than the wall (default 1)",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from altar.dashboard.serve import parse_hostport

    try:
        listen = parse_hostport(args.listen, "--listen")
    except ValueError as e:
        print(f"altar demo-web: {e}", file=sys.stderr)
        return 2
    if args.robots > MAX_DEMO_ROBOTS:
        print(f"altar demo-web: --robots {args.robots} is above {MAX_DEMO_ROBOTS}", file=sys.stderr)
        return 2
    if args.robots > 1 and args.scenario:
        print("altar demo-web: --robots N uses in-memory robots, not --scenario", file=sys.stderr)
        return 2
    if args.scenario:
        if args.fake:
            print(
                "altar demo-web: --scenario needs the simulated robot, not --fake", file=sys.stderr
            )
            return 2
        from altar.sim.scenario import ScenarioError, load_scenario

        try:
            load_scenario(args.scenario)  # a bad file is named here, before anything starts
        except ScenarioError as e:
            print(f"altar demo-web: {e}", file=sys.stderr)
            return 2
    if args.robots > 1:
        return asyncio.run(_fleet_demo(args, listen))
    return asyncio.run(_demo(args, listen))


async def _start_robot(
    kind: str, args: argparse.Namespace, extra: tuple[str, ...] = ()
) -> tuple[Any, str, int] | None:
    cmd = [sys.executable, "-m", "altar.cli", kind, "--listen", "127.0.0.1:0", *extra]
    cmd += ["--time-scale", repr(args.time_scale)]
    if kind == "robot":
        cmd.append("--calibrated")
        if args.scenario:
            cmd += ["--scenario", args.scenario]
    proc = await asyncio.create_subprocess_exec(
        *cmd, stdout=asyncio.subprocess.PIPE, preexec_fn=_die_with_parent
    )
    assert proc.stdout is not None
    loop = asyncio.get_running_loop()
    deadline = loop.time() + ROBOT_START_TIMEOUT_S
    while True:
        try:
            line = await asyncio.wait_for(proc.stdout.readline(), max(0.0, deadline - loop.time()))
        except TimeoutError:
            line = b""
        if not line:
            await _stop(proc)
            return None
        match = _READY[kind].search(line.decode(errors="replace"))
        if match:
            return proc, match.group(1), int(match.group(2))


def _die_with_parent() -> None:
    """In the robot's process before exec: on Linux, get SIGTERM when demo-web dies, even by
    SIGKILL, so no simulated robot is left running on its own."""
    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError):
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)


async def _stop(proc: Any) -> None:
    if proc.returncode is None:
        with contextlib.suppress(ProcessLookupError):
            proc.terminate()
        try:
            await asyncio.wait_for(proc.wait(), 5.0)
        except TimeoutError:
            with contextlib.suppress(ProcessLookupError):
                proc.kill()
            await proc.wait()


async def _demo(args: argparse.Namespace, listen: tuple[str, int]) -> int:
    from altar.dashboard.app import Dashboard
    from altar.dashboard.serve import serve

    # The in-memory robot stands in for a simulated robot that cannot start, but not for a
    # scenario the user asked for: that would silently show another world.
    kinds = ["serve-fake"] if args.fake else ["robot"] if args.scenario else ["robot", "serve-fake"]
    started = None
    for kind in kinds:
        print(f"altar demo-web: starting `altar {kind}`…", flush=True)
        started = await _start_robot(kind, args)
        if started is not None:
            break
        print(f"altar demo-web: `altar {kind}` did not start", file=sys.stderr)
    if started is None:
        return 1
    proc, host, port = started
    print(f"altar demo-web: robot ({kind}) on {host}:{port}", flush=True)

    def ready(url: str) -> None:
        print(f"altar demo-web: open {url} in a browser (Ctrl-C stops)", flush=True)

    try:
        return await serve(Dashboard(host, port), *listen, ready)
    except OSError as e:
        print(f"altar demo-web: {e} (try --listen 127.0.0.1:0)", file=sys.stderr)
        return 2
    finally:
        await _stop(proc)


async def _fleet_demo(args: argparse.Namespace, listen: tuple[str, int]) -> int:
    from altar.dashboard.app import Dashboard
    from altar.dashboard.fleetview import RobotSpec
    from altar.dashboard.serve import serve
    from altar.fake_robot import FakeRobotParams
    from altar.geo import LocalFrame

    p = FakeRobotParams()
    frame = LocalFrame.at(p.start_lat_deg, p.start_lon_deg)
    procs: list[Any] = []
    specs: list[RobotSpec] = []
    try:
        for k in range(args.robots):
            lat, lon = frame.to_latlon(k * DEMO_SPACING_M, 0.0)
            print(f"altar demo-web: starting `altar serve-fake` r{k + 1}…", flush=True)
            started = await _start_robot("serve-fake", args, ("--start", f"{lat!r},{lon!r}"))
            if started is None:
                print(f"altar demo-web: `altar serve-fake` r{k + 1} did not start", file=sys.stderr)
                return 1
            proc, host, port = started
            procs.append(proc)
            specs.append(RobotSpec(f"r{k + 1}", host, port))
            print(f"altar demo-web: robot r{k + 1} (serve-fake) on {host}:{port}", flush=True)

        def ready(url: str) -> None:
            print(f"altar demo-web: open {url} in a browser (Ctrl-C stops)", flush=True)

        origin = (frame.origin_lat_deg, frame.origin_lon_deg)
        try:
            return await serve(Dashboard(robots=specs, origin=origin), *listen, ready)
        except OSError as e:
            print(f"altar demo-web: {e} (try --listen 127.0.0.1:0)", file=sys.stderr)
            return 2
    finally:
        for proc in procs:
            await _stop(proc)
