"""`altar world`: the simulated world and its byte-level device emulators, in a process of their
own, for `altar robot --config` to run against exactly as on hardware."""

from __future__ import annotations

import argparse
import asyncio
import sys
from pathlib import Path
from typing import Any

from altar.cli.logsetup import configure_logging
from altar.runtime.signals import stop_on_signals
from altar.sim.scenario import ScenarioError, load_scenario

_DESCRIPTION = """\
Run a scenario's world in wall time behind the devices a real RobuROC4 has: the MB100 GPS and the
OS5000 compass on pseudo-terminals (symlinks DIR/gps and DIR/compass), the robuBOX on a UDP port
of 127.0.0.1. Once they are up, write OUT.toml (atomically): a robot.toml for them, configured as
the scenario's [robot] table says. Then, in another shell:

    altar robot --config OUT.toml

runs the onboard runtime against them as on hardware. The world keeps running when that robot is
killed: the emulated base's 1 s watchdog stops the vehicle, and a robot started again with the
same OUT.toml finds the same devices. The scenario's [faults] are injected on the world's clock
(seconds since this process started the world). Ctrl-C or SIGTERM stops every device.

A fleet scenario ([fleet] robots = N or [[robots]] entries, docs/fleet.md) runs one world for the
whole team: each robot its own devices (DIR/NAME/gps, DIR/NAME/compass, its own robuBOX port)
and its own robot.toml, --robot-toml-dir DIR/NAME.toml; then one `altar robot --config
DIR/NAME.toml` per robot. The bodies are checked against each other in the world: a contact
(bodies overlapping) is logged and presses the robots' bumpers while they touch; on exit the
world prints the smallest centre-to-centre distance and the number of contacts. The robots' MCC
ports are --mcc-listen's port + k for robot k (0: any free port each). Robot-aimed [faults]: a
robot "stop" presses its bumper for good; gps or compass "silence" mutes its device."""


def _host_port(text: str) -> str:
    host, _, port = text.rpartition(":")
    if not host or not port.isdigit() or not 0 <= int(port) <= 65535:
        raise argparse.ArgumentTypeError(f"{text!r} is not HOST:PORT")
    return text


def _port(text: str) -> int:
    if not text.isdigit() or not 0 <= int(text) <= 65535:
        raise argparse.ArgumentTypeError(f"{text!r} is not a UDP port (0..65535)")
    return int(text)


def register(sub: Any) -> None:
    p = sub.add_parser(
        "world",
        help="run a simulated world and its device emulators for `altar robot --config`",
        description=_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--scenario", required=True, metavar="FILE", help="the scenario file (TOML)")
    p.add_argument(
        "--robot-toml",
        metavar="OUT.toml",
        help="where to write the robot.toml for the emulated devices (one-robot scenarios)",
    )
    p.add_argument(
        "--robot-toml-dir",
        metavar="DIR",
        help="fleet scenarios: write one robot.toml per robot, DIR/NAME.toml (created if missing)",
    )
    p.add_argument(
        "--devices",
        metavar="DIR",
        help="directory for the pty symlinks gps and compass (default: OUT.toml's directory; "
        "a fleet's: DIR/NAME/ for each robot, default the --robot-toml-dir)",
    )
    p.add_argument(
        "--base-port",
        type=_port,
        default=0,
        metavar="PORT",
        help="UDP port of the emulated robuBOX on 127.0.0.1 (default 0: any free port; a "
        "fleet's robot k: PORT + k)",
    )
    p.add_argument(
        "--mcc-listen",
        type=_host_port,
        default="127.0.0.1:7310",
        metavar="HOST:PORT",
        help="the MCC listen address written into OUT.toml (default %(default)s)",
    )
    p.add_argument(
        "--calibrated",
        action="store_true",
        help="also write calibration.toml beside OUT.toml with the world's true compass "
        "offset (demos; a real robot learns it in calibration mode)",
    )
    p.add_argument(
        "--log-dir",
        metavar="DIR",
        help="fleet scenarios: on exit, write each robot's true trajectory (10 Hz, the "
        "simulation contract's columns; segment -1, mode 0) to DIR/NAME.csv",
    )
    p.add_argument("-v", "--verbose", action="count", default=0, help="more log output")
    p.set_defaults(func=run)


def _is_fleet(path: str) -> bool:
    """A scenario with [fleet] or [[robots]] (an unreadable one is left to the parser to name)."""
    import tomllib

    try:
        data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return False
    return "fleet" in data or "robots" in data


def run(args: argparse.Namespace) -> int:
    configure_logging(args.verbose)
    if _is_fleet(args.scenario):
        from altar.cli.world_fleet import run_fleet

        return run_fleet(args)
    if args.robot_toml_dir is not None:
        print(
            f"altar world: --robot-toml-dir is for fleet scenarios; {args.scenario} has no "
            "[fleet] or [[robots]] (give --robot-toml OUT.toml)",
            file=sys.stderr,
        )
        return 2
    if args.robot_toml is None:
        print("altar world: --robot-toml OUT.toml is required", file=sys.stderr)
        return 2
    if args.log_dir is not None:
        print(
            "altar world: --log-dir is for fleet scenarios (a robot's own log: altar robot --log)",
            file=sys.stderr,
        )
        return 2
    try:
        scenario = load_scenario(args.scenario)
    except ScenarioError as e:
        print(f"altar world: {e}", file=sys.stderr)
        return 2
    out = Path(args.robot_toml)
    if not out.parent.is_dir():
        print(
            f"altar world: --robot-toml {out}: there is no directory {out.parent}", file=sys.stderr
        )
        return 2
    if out.is_dir():
        print(f"altar world: --robot-toml {out}: is a directory", file=sys.stderr)
        return 2
    devices = Path(args.devices) if args.devices else out.parent
    if not devices.is_dir():
        print(f"altar world: --devices {devices}: not a directory", file=sys.stderr)
        return 2
    return asyncio.run(_serve(args, scenario, out, devices))


async def _serve(args: argparse.Namespace, scenario: Any, out: Path, devices: Path) -> int:
    from altar.sim.world_host import WorldHost, utc_time_of_day_s

    stop = stop_on_signals()
    host = WorldHost(scenario, devices, base_port=args.base_port, utc_at_t0_s=utc_time_of_day_s())
    try:
        await host.start()
    except OSError as e:
        print(f"altar world: could not start the devices: {e}", file=sys.stderr)
        await host.stop()
        return 1
    try:
        return await _publish(args, scenario, out, host, stop)
    except OSError as e:
        print(f"altar world: cannot write {e.filename or out}: {e.strerror or e}", file=sys.stderr)
        return 2
    finally:
        await host.stop()


async def _publish(
    args: argparse.Namespace, scenario: Any, out: Path, host: Any, stop: asyncio.Event
) -> int:
    from altar.estimation.calibration import CompassCalibration, dump_calibration
    from altar.sim.world_host import write_atomically

    calibration = None
    if args.calibrated:
        cal = CompassCalibration(
            heading_offset_deg=scenario.sensors.mag_mount_deg,
            source="altar world --calibrated (world truth)",
        )
        path = out.parent / "calibration.toml"
        write_atomically(path, dump_calibration(cal))
        calibration = path.name
    write_atomically(out, host.robot_toml(args.mcc_listen, calibration))
    bh, bp = host.base_address
    gps, compass = host.gps, host.compass
    print(f"altar world: GPS (MB100) on {gps.link_path} -> {gps.link.slave_name}")
    print(f"altar world: compass (OS5000) on {compass.link_path} -> {compass.link.slave_name}")
    print(f"altar world: robuBOX on udp {bh}:{bp}")
    if scenario.faults:
        for f in scenario.faults.all:
            print(f"altar world: fault scheduled: {f.describe()}")
    print(f"altar world: robot.toml written to {out}", flush=True)
    print(f"altar world: now run: altar robot --config {out}", file=sys.stderr, flush=True)
    await stop.wait()
    return 0
