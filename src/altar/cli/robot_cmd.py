"""`altar robot`: the onboard runtime — simulated (default) or on real hardware (--config)."""

from __future__ import annotations

import argparse
import asyncio
import logging
import sys
from pathlib import Path
from typing import Any

from altar.cli.argtypes import directory, existing_file, non_negative_float, output_file
from altar.cli.logsetup import configure_logging
from altar.runtime.signals import stop_on_signals
from altar.runtime.state_store import CALIBRATION_FILE, LOGS_DIR
from altar.sim.scenario import ScenarioError, load_scenario
from altar.tls import TlsError

log = logging.getLogger("altar.robot")


#: Where the MCC server listens unless told otherwise.
DEFAULT_LISTEN = ("127.0.0.1", 7310)


def _host_port(text: str) -> tuple[str, int]:
    host, _, port = text.rpartition(":")
    if not host or not port.isdigit() or not 0 <= int(port) <= 65535:
        raise argparse.ArgumentTypeError(f"{text!r} is not HOST:PORT")
    return host, int(port)


def register(sub: Any) -> None:
    p = sub.add_parser(
        "robot",
        help="run the onboard runtime: a simulated robot by default, real hardware with --config",
        description=(
            "Without --config: the simulated robot — the real runtime and drivers, with the GPS "
            "and compass emulated on pseudo-terminals and the robuBOX on loopback UDP. The MCC "
            "port opens once the first GPS, compass and base samples have arrived. Ctrl-C or "
            "SIGTERM stops the vehicle, then every emulator, then exits."
        ),
    )
    p.add_argument(
        "--config",
        metavar="FILE",
        help="robot.toml for real hardware (see docs/robot.example.toml)",
    )
    p.add_argument("--scenario", metavar="FILE", help="simulated world from a scenario file")
    p.add_argument(
        "--preload-route",
        action="store_true",
        help="load the scenario's waypoints as the route at start",
    )
    p.add_argument("--controller", metavar="NAME", help="guidance law (overrides scenario/config)")
    p.add_argument(
        "--time-scale",
        type=float,
        default=1.0,
        metavar="N",
        help="run the simulated world and the robot clock N× faster than the wall",
    )
    p.add_argument(
        "--listen",
        type=_host_port,
        default=None,
        metavar="HOST:PORT",
        help="MCC listen address (default: robot.toml's with --config, else 127.0.0.1:7310)",
    )
    p.add_argument(
        "--log",
        type=output_file,
        metavar="FILE.csv",
        help="write the simulated world's TRUE trajectory (simulation.md's CSV)",
    )
    p.add_argument(
        "--calibration",
        metavar="FILE",
        help="calibration file to load and to store calibration mode's result in",
    )
    p.add_argument(
        "--calibrated",
        action="store_true",
        help="start calibrated with the world's true offset (demos)",
    )
    p.add_argument(
        "--no-require-rtk",
        action="store_true",
        help="allow auto without RTK fixed (and ignore RTK loss)",
    )
    p.add_argument(
        "--rtk-loss",
        choices=("stop", "slow"),
        default="stop",
        help="what losing RTK fixed does in auto (default stop)",
    )
    p.add_argument(
        "--tls",
        type=directory,
        metavar="DIR",
        help="serve the MCC over mutual TLS with the keys of `altar keys init DIR`",
    )
    p.add_argument(
        "--allow-client",
        action="append",
        metavar="NAME",
        help="with --tls: only this MCC certificate name (repeatable)",
    )
    p.add_argument(
        "--insecure",
        action="store_true",
        help="allow plain TCP on a non-loopback address (anyone on the network "
        "could read and command the robot)",
    )
    p.add_argument(
        "--max-xte-abort",
        type=non_negative_float,
        default=None,
        metavar="M",
        help="stop in auto when the cross-track error exceeds M metres after acquisition "
        "(default 1.0; 0 turns the check off; with --config robot.toml's [controller] "
        "max_xte_abort_m says it)",
    )
    p.add_argument(
        "--link-timeout",
        type=float,
        default=5.0,
        metavar="S",
        help="the controlling MCC is lost after S wall seconds without a packet (default 5)",
    )
    p.add_argument(
        "--link-loss",
        choices=("hold", "continue"),
        default="hold",
        help="in auto, a lost MCC: hold (stop, default) or continue the route, then stop",
    )
    p.add_argument(
        "--battery-low-pct",
        type=int,
        default=20,
        metavar="P",
        help="battery below P %% sends 0x01 (default 20)",
    )
    p.add_argument(
        "--battery-low-hold", action="store_true", help="also stop in auto when the battery is low"
    )
    p.add_argument(
        "--mavlink",
        action="append",
        type=_mavlink_url,
        metavar="URL",
        help="also serve MAVLink 2 (an ArduPilot rover for QGroundControl, Mission Planner, "
        "MAVSDK): udpout:HOST:PORT, udpin:HOST:PORT or tcpin:HOST:PORT (repeatable; "
        "docs/mavlink.md)",
    )
    p.add_argument(
        "--mavlink-key",
        type=existing_file,
        metavar="FILE",
        help="sign MAVLink with the key of `altar keys mavlink FILE` (required off loopback "
        "unless --insecure)",
    )
    p.add_argument(
        "--mavlink-sysid", type=int, default=None, metavar="N", help="MAVLink system id (1)"
    )
    p.add_argument(
        "--state",
        "--state-dir",
        dest="state_dir",
        type=directory,
        metavar="DIR",
        help="the robot's state directory, kept across crashes and restarts: the route, cursor, "
        "mission origin, geofence and parameters (state.json), the calibration "
        "(calibration.toml), the MAVLink signing timestamp and the recordings (logs/). "
        "Default with --config: the configuration file's folder; otherwise none (nothing kept)",
    )
    p.add_argument(
        "--ntrip",
        type=_ntrip_where,
        metavar="HOST:PORT/MOUNTPOINT",
        help="RTK corrections from this NTRIP caster to the GPS receiver (docs/rtk.md; "
        "replaces robot.toml's [ntrip] host, port and mountpoint)",
    )
    p.add_argument("--ntrip-user", metavar="USER", help="NTRIP user name")
    p.add_argument(
        "--ntrip-password-env",
        metavar="VAR",
        help="environment variable holding the NTRIP password (never logged)",
    )
    rec = p.add_argument_group(
        "flight recorder",
        "MCAP recordings (docs/recorder.md): on by default with a state directory (--state, "
        "or --config's), into its logs/, named <UTC>Z-<pid>.mcap and rotated",
    )
    rec.add_argument("--record", metavar="FILE.mcap", help="record the run into this file")
    rec.add_argument(
        "--no-record",
        action="store_true",
        help="with a state directory: do not record (default: record)",
    )
    rec.add_argument(
        "--record-max-mb",
        type=float,
        metavar="MB",
        help="start a new file once one holds MB megabytes (default with a state directory: "
        f"{DEFAULT_RECORD_MAX_MB:g}; otherwise one file)",
    )
    rec.add_argument(
        "--record-keep",
        type=int,
        metavar="N",
        help="keep the N newest recordings in the directory, delete older ones (default with "
        f"a state directory: {DEFAULT_RECORD_KEEP}; otherwise all)",
    )
    rec.add_argument(
        "--foxglove",
        nargs="?",
        const="",
        metavar="HOST:PORT",
        help="serve the run live to Foxglove or Lichtblick over WebSocket (default "
        "127.0.0.1:8765; another address needs --insecure)",
    )
    fence = p.add_argument_group(
        "geofence",
        "a field file as the geofence (docs/field.md, 'Geofence'): waypoints outside it or in "
        "a hole are refused (0x03); the vehicle's centre leaving it or entering a hole is a "
        "safety stop (0x08). Replaces robot.toml's [mission] geofence.",
    )
    fence.add_argument(
        "--geofence",
        metavar="FIELD",
        help="field file (GeoJSON, KML, WKT, ISOXML TASKDATA.XML); its holes are keep-out areas",
    )
    fence.add_argument(
        "--geofence-margin",
        type=float,
        default=None,
        metavar="M",
        help="how far (m) the vehicle's centre may go past the field's edge or into a hole "
        "before the stop (default 0.5; negative: that far inside)",
    )
    fence.add_argument(
        "--geofence-part",
        type=int,
        default=None,
        metavar="N",
        help="which polygon of a file holding several (1-based)",
    )
    p.add_argument("-v", "--verbose", action="count", default=0, help="more log output")
    p.set_defaults(func=run)


def _ntrip_where(text: str) -> tuple[str, int, str]:
    where, _, mount = text.partition("/")
    host, _, port = where.rpartition(":")
    if not host or not port.isdigit() or not 0 < int(port) <= 65535 or not mount:
        raise argparse.ArgumentTypeError(f"{text!r} is not HOST:PORT/MOUNTPOINT")
    return host, int(port), mount


def ntrip_options(args: argparse.Namespace, base: Any = None) -> Any:
    """The NTRIP settings: robot.toml's [ntrip] (base), overridden by the command line."""
    from dataclasses import replace

    from altar.rtk.ntrip_config import NtripConfig

    where = getattr(args, "ntrip", None)
    user = getattr(args, "ntrip_user", None)
    env = getattr(args, "ntrip_password_env", None)
    if where is None and base is None:
        if user or env:
            raise ValueError("--ntrip-user and --ntrip-password-env need --ntrip")
        return None
    if base is None:
        assert where is not None
        return replace(
            NtripConfig(where[0], where[2], port=where[1]),
            user=user or "",
            password_env=env,
        )
    n = base
    if where is not None:
        n = replace(n, host=where[0], port=where[1], mountpoint=where[2])
    if user:
        n = replace(n, user=user)
    if env:
        n = replace(n, password_env=env, password_file=None)
    return n


def _mavlink_url(text: str) -> Any:
    from altar.mavlink.config import parse_url

    try:
        return parse_url(text)
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def mavlink_options(args: argparse.Namespace, base: Any = None) -> Any:
    """The MAVLink settings: robot.toml's [mavlink] (base), overridden by the command line."""
    from dataclasses import replace

    from altar.mavlink.config import MavlinkConfig

    urls = getattr(args, "mavlink", None)
    key = getattr(args, "mavlink_key", None)
    sysid = getattr(args, "mavlink_sysid", None)
    state = getattr(args, "state_dir", None)
    if not (urls or key or sysid is not None or state):
        return base
    m = base if base is not None else MavlinkConfig()
    if urls:
        m = replace(m, urls=tuple(urls))
    if key:
        m = replace(m, signing_key_file=Path(key))
    if sysid is not None:
        m = replace(m, sysid=sysid)
    if state:
        m = replace(m, state_dir=Path(state))
    return m


def geofence_options(args: argparse.Namespace, planner: Any) -> Any:
    """The planner's configuration with --geofence FIELD applied (ValueError names the file);
    without --geofence the configuration's own. A fence needs the mission frame from the start:
    without a configured origin the fence's first vertex becomes it."""
    from dataclasses import replace

    from altar.field.fence import DEFAULT_GEOFENCE_MARGIN_M
    from altar.fieldwork.fence import load_geofence

    path = getattr(args, "geofence", None)
    margin = getattr(args, "geofence_margin", None)
    part = getattr(args, "geofence_part", None)
    if path is None:
        if margin is not None or part is not None:
            raise ValueError("--geofence-margin and --geofence-part need --geofence FIELD")
        return planner
    fence = load_geofence(path, DEFAULT_GEOFENCE_MARGIN_M if margin is None else margin, part)
    origin = planner.origin if planner.origin is not None else fence.exterior[0]
    return replace(planner, origin=origin, geofence=fence.exterior, geofence_holes=fence.holes)


DEFAULT_RECORD_MAX_MB = 100.0
DEFAULT_RECORD_KEEP = 20


def state_directory(args: argparse.Namespace, config_path: Path | None = None) -> Path | None:
    """The robot's state directory: --state, else (with --config) the configuration file's
    folder, else none (nothing is kept). ValueError if it names something else than a folder."""
    state = getattr(args, "state_dir", None)
    config = config_path or getattr(args, "config", None)
    if state:
        d = Path(state)
        if d.exists() and not d.is_dir():
            raise ValueError(f"--state {state}: not a directory")
        return d
    if config:
        return Path(config).parent / _configured_state_dir(Path(config))
    return None


def _configured_state_dir(config: Path) -> str:
    """robot.toml's [state] dir (relative to its folder; `altar world` writes one per robot of
    a fleet, whose files share a folder), else "." (the folder itself)."""
    import tomllib

    try:
        data = tomllib.loads(config.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return "."  # load_robot_config reports it, naming the file
    state = data.get("state")
    d = state.get("dir") if isinstance(state, dict) else None
    return d if isinstance(d, str) and d else "."


def calibration_file(args: argparse.Namespace, configured: Path | None) -> Path | None:
    """The calibration file: --calibration, else robot.toml's [calibration] file, else
    calibration.toml in the state directory; None without any (a temporary one is used)."""
    if getattr(args, "calibration", None):
        return Path(args.calibration)
    if configured is not None:
        return configured
    state = state_directory(args)
    return None if state is None else state / CALIBRATION_FILE


def record_options(args: argparse.Namespace, config_path: Path | None) -> Any:
    """The recorder's options from the flags (None: no recording); ValueError if bad."""
    from altar.recorder.live import check_live_policy, parse_live_address
    from altar.recorder.robot import RecordOptions

    live = None
    if args.foxglove is not None:
        live = parse_live_address(args.foxglove)
        check_live_policy(live[0], args.insecure)
    if args.no_record and args.record:
        raise ValueError("--no-record and --record exclude each other")
    path = Path(args.record) if args.record else None
    directory = None
    max_mb, keep = args.record_max_mb, args.record_keep
    config_text = None
    if config_path is not None:
        try:
            config_text = config_path.read_text(encoding="utf-8")
        except OSError:
            config_text = None  # load_robot_config reports it, naming the file
    state = state_directory(args, config_path)
    if state is not None and path is None and not args.no_record:
        directory = state / LOGS_DIR  # the recordings live in the robot's state directory
        max_mb = DEFAULT_RECORD_MAX_MB if max_mb is None else max_mb
        keep = DEFAULT_RECORD_KEEP if keep is None else keep
    if path is None and directory is None:
        if max_mb is not None or keep is not None:
            raise ValueError("--record-max-mb and --record-keep need a recording (--record FILE)")
        if live is None:
            return None
    if path is not None and path.suffix != ".mcap":
        raise ValueError(f"--record {args.record}: the file name must end in .mcap")
    if path is not None and not path.parent.is_dir():
        raise ValueError(f"--record {args.record}: there is no directory {path.parent}")
    return RecordOptions(path, directory, max_mb, keep, live, config_text)


def run(args: argparse.Namespace) -> int:
    configure_logging(args.verbose)
    try:
        record = record_options(args, Path(args.config) if args.config else None)
    except (ValueError, OSError) as e:
        print(f"altar robot: {e}", file=sys.stderr)
        return 2
    if args.tls:
        from altar.tls import server_context

        try:
            server_context(Path(args.tls))  # a bad key folder is named before anything starts
        except (TlsError, OSError) as e:  # ssl.SSLError is an OSError
            print(f"altar robot: --tls {args.tls}: {e}", file=sys.stderr)
            return 2
    if args.config:
        from altar.runtime.hardware import run_hardware

        if args.max_xte_abort is not None:
            print(
                "altar robot: --max-xte-abort is for --scenario runs; with --config set "
                "[controller] max_xte_abort_m in robot.toml",
                file=sys.stderr,
            )
            return 2

        return run_hardware(args, record)
    if args.allow_client and not args.tls:
        print("altar robot: --allow-client needs --tls DIR", file=sys.stderr)
        return 2
    from altar.runtime.simulated import (
        MAX_TIME_SCALE,
        SimulatedRobot,
        SimulatedRobotOptions,
        default_scenario,
    )

    if not 0 < args.time_scale <= MAX_TIME_SCALE:
        print(
            f"altar robot: --time-scale {args.time_scale} is not in (0, {MAX_TIME_SCALE:g}]",
            file=sys.stderr,
        )
        return 2

    try:
        mavlink = mavlink_options(args)
        ntrip = ntrip_options(args)
        state = state_directory(args)
    except ValueError as e:
        print(f"altar robot: {e}", file=sys.stderr)
        return 2

    try:
        scenario = load_scenario(args.scenario) if args.scenario else default_scenario()
    except ScenarioError as e:
        print(f"altar robot: {e}", file=sys.stderr)
        return 2
    from altar.runtime.planner_node import PlannerConfig

    try:
        # The simulated robot's mission frame is the scenario's origin.
        planner = geofence_options(args, PlannerConfig(origin=scenario.origin))
    except ValueError as e:
        print(f"altar robot: {e}", file=sys.stderr)
        return 2
    options = SimulatedRobotOptions(
        scenario=scenario,
        time_scale=args.time_scale,
        listen_host=(args.listen or DEFAULT_LISTEN)[0],
        listen_port=(args.listen or DEFAULT_LISTEN)[1],
        log_path=Path(args.log) if args.log else None,
        calibration_path=calibration_file(args, None),
        calibrated=args.calibrated,
        preload_route=args.preload_route,
        controller=args.controller,
        require_rtk_fixed=not args.no_require_rtk,
        rtk_loss=args.rtk_loss,
        max_xte_abort_m=1.0 if args.max_xte_abort is None else (args.max_xte_abort or None),
        tls_dir=Path(args.tls) if args.tls else None,
        allowed_clients=frozenset(args.allow_client) if args.allow_client else None,
        insecure=args.insecure,
        link_timeout_s=args.link_timeout,
        link_loss=args.link_loss,
        battery_low_pct=args.battery_low_pct,
        battery_low_hold=args.battery_low_hold,
        record=record,
        mavlink=mavlink,
        ntrip=ntrip,
        state_dir=state,
        planner=planner,
    )
    try:
        return asyncio.run(_serve(SimulatedRobot(options)))
    except ValueError as e:
        print(f"altar robot: {e}", file=sys.stderr)
        return 2


async def _serve(robot: Any) -> int:
    stop = stop_on_signals()
    try:
        await robot.start()
    except (ValueError, TlsError) as e:  # the listen policy, or a bad key folder
        print(f"altar robot: {e}", file=sys.stderr)
        await robot.stop()
        return 2
    except (OSError, TimeoutError) as e:
        print(f"altar robot: could not start: {e}", file=sys.stderr)
        await robot.stop()
        return 1
    print(f"altar robot: MCC port open on {robot.options.listen_host}:{robot.port}", flush=True)
    for f in robot.options.scenario.faults.all:
        print(f"altar robot: fault scheduled: {f.describe()}", flush=True)
    mavlink = robot.runtime.mavlink
    if mavlink is not None:
        where = ", ".join(f"{k}:{h}:{p}" for k, h, p in mavlink.addresses)
        print(f"altar robot: MAVLink on {where}", flush=True)
    waiter = asyncio.create_task(robot.wait())
    stopper = asyncio.create_task(stop.wait())
    await asyncio.wait({waiter, stopper}, return_when=asyncio.FIRST_COMPLETED)
    stopper.cancel()
    await robot.stop()
    waiter.cancel()
    return 0
