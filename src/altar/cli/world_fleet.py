"""`altar world` with a fleet scenario: one world, each robot its own devices and robot.toml."""

from __future__ import annotations

import argparse
import asyncio
import sys
from pathlib import Path
from typing import Any

from altar.runtime.signals import stop_on_signals

PROG = "altar world"


def _fail(message: str) -> int:
    print(f"{PROG}: {message}", file=sys.stderr)
    return 2


def run_fleet(args: argparse.Namespace) -> int:
    from altar.fleetwork.scenario import load_fleet_scenario
    from altar.sim.scenario import ScenarioError

    if args.robot_toml is not None:
        return _fail(
            f"--robot-toml: {args.scenario} is a fleet scenario; give --robot-toml-dir DIR "
            "(one DIR/NAME.toml per robot)"
        )
    if args.robot_toml_dir is None:
        return _fail(f"{args.scenario} is a fleet scenario: --robot-toml-dir DIR is required")
    try:
        fs = load_fleet_scenario(args.scenario)
    except ScenarioError as e:
        return _fail(str(e))
    out = Path(args.robot_toml_dir)
    if out.exists() and not out.is_dir():
        return _fail(f"--robot-toml-dir {out}: not a directory")
    if not out.parent.is_dir():
        return _fail(f"--robot-toml-dir {out}: there is no directory {out.parent}")
    devices = (Path(args.devices) if args.devices else out).resolve()
    if args.devices and not devices.is_dir():
        return _fail(f"--devices {devices}: not a directory")
    host, _, port = args.mcc_listen.rpartition(":")
    if int(port) and int(port) + len(fs.members) - 1 > 65535:
        return _fail(
            f"--mcc-listen {args.mcc_listen}: {len(fs.members)} robots need ports up to "
            f"{int(port) + len(fs.members) - 1}, above 65535"
        )
    if args.base_port and args.base_port + len(fs.members) - 1 > 65535:
        return _fail(
            f"--base-port {args.base_port}: {len(fs.members)} robots need ports above 65535"
        )
    if args.log_dir is not None:
        from altar.cli.sim_cmd import plot_dir_problem

        if problem := plot_dir_problem("--log-dir", args.log_dir):
            return _fail(problem)
    try:
        out.mkdir(exist_ok=True)
    except OSError as e:
        return _fail(f"--robot-toml-dir {out}: {e.strerror or e}")
    return asyncio.run(_serve(args, fs, out, devices, host, int(port)))


async def _serve(
    args: argparse.Namespace, fs: Any, out: Path, devices: Path, mcc_host: str, mcc_port: int
) -> int:
    from altar.fleetwork.world_host import FleetWorldHost
    from altar.sim.world_host import utc_time_of_day_s

    stop = stop_on_signals()
    team = FleetWorldHost(fs, devices, base_port=args.base_port, utc_at_t0_s=utc_time_of_day_s())
    try:
        await team.start()
    except OSError as e:
        print(f"{PROG}: could not start the devices: {e}", file=sys.stderr)
        await team.stop()
        return 1
    try:
        _publish(args, team, out, mcc_host, mcc_port)
        print(
            f"{PROG}: now run, per robot: altar robot --config {out}/NAME.toml",
            file=sys.stderr,
            flush=True,
        )
        await stop.wait()
        print(f"{PROG}: {team.summary()}", flush=True)
        if args.log_dir is not None:
            logs = Path(args.log_dir)
            logs.mkdir(parents=True, exist_ok=True)
            for name, tr in team.trajectories.items():
                tr.write_csv(logs / f"{name}.csv")
            print(f"{PROG}: true trajectories written to {logs}", flush=True)
        return 0
    except OSError as e:
        print(f"{PROG}: cannot write {e.filename or out}: {e.strerror or e}", file=sys.stderr)
        return 2
    finally:
        await team.stop()


def _publish(args: argparse.Namespace, team: Any, out: Path, mcc_host: str, mcc_port: int) -> None:
    from altar.estimation.calibration import CompassCalibration, dump_calibration
    from altar.sim.world_host import write_atomically

    for k, (name, host) in enumerate(zip(team.names, team.hosts, strict=True)):
        calibration = None
        if args.calibrated:
            cal = CompassCalibration(
                heading_offset_deg=host.scenario.sensors.mag_mount_deg,
                source="altar world --calibrated (world truth)",
            )
            path = out / f"{name}.calibration.toml"
            write_atomically(path, dump_calibration(cal))
            calibration = path.name
        listen = f"{mcc_host}:{mcc_port + k if mcc_port else 0}"
        toml = out / f"{name}.toml"
        # Its own state directory (route, cursor, recordings): the files share a folder.
        (out / name).mkdir(exist_ok=True)
        write_atomically(toml, host.robot_toml(listen, calibration, name))
        bh, bp = host.base_address
        s = team.starts[k]
        print(
            f"{PROG}: {name}: GPS {host.gps.link_path}, compass {host.compass.link_path}, "
            f"robuBOX udp {bh}:{bp}, start ({s.x_m:.2f}, {s.y_m:.2f}) m heading "
            f"{s.heading_deg:.1f}°; robot.toml {toml}"
        )
    for f in team.scenario.faults:
        dur = "" if f.for_s == float("inf") else f" for {f.for_s:g} s"
        print(f"{PROG}: fault scheduled: {f.robot} {f.device} {f.kind} at {f.at_s:g} s{dur}")
    print(f"{PROG}: {len(team.names)} robot.toml files written to {out}", flush=True)
