"""`altar mcc`: the dummy MCC of appendix B, one protocol command per subcommand.

Exit status: 0 success, 1 the robot refused (the message names the error code), 2 usage, file or
connection errors. `altar mcc run` adds 3 (failsafe stop) and 4 (link lost, robot restarted).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import math
import sys
import time
from collections.abc import Awaitable, Callable
from pathlib import Path
from typing import Any

from altar.cli.argtypes import address, any_float, int_in, port, positive_float, seconds
from altar.client import CommandRefused, ConnectionLost, MccClient
from altar.mission.routefile import RouteFileError, parse_route
from altar.protocol import (
    MODE_NAMES,
    MODES_BY_NAME,
    SENSOR_NAMES,
    SENSORS_BY_NAME,
    AimStatus,
    BatteryStatus,
    DiagnosticsStatus,
    DifferentialStatus,
    GpsStatus,
    GuidanceStatus,
    LocalisationStatus,
    MagnetometerStatus,
    Mode,
    PoseStatus,
    ResponseCode,
    SensorId,
    Status,
)
from altar.protocol.codes import (
    system_error_meaning,
)
from altar.protocol.route import merged_route
from altar.server import DEFAULT_HOST, DEFAULT_PORT

PROG = "altar mcc"


class UsageError(Exception):
    """A bad file or argument: exit 2."""


# --------------------------------------------------------------------------- argparse


def _non_negative(text: str) -> float:
    value = float(text)
    if not (value >= 0.0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number ≥ 0")
    return value


def robot_address(args: argparse.Namespace) -> tuple[str, int]:
    """--robot HOST:PORT, or its aliases --host / --port; both forms at once must agree."""
    host: str | None = args.host
    port: int | None = args.port
    if args.robot is not None:
        r_host, r_port = args.robot
        if (host is not None and host != r_host) or (port is not None and port != r_port):
            raise UsageError(
                f"--robot {r_host}:{r_port} disagrees with --host/--port; give one of them"
            )
        return r_host, r_port
    return host or DEFAULT_HOST, DEFAULT_PORT if port is None else port


def _non_negative_int(text: str) -> int:
    value = int(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"{text!r} is negative")
    return value


def _rate_hz(text: str) -> float:
    """A subscription rate the protocol can carry: a period of 1..6667 ticks of 10 ms."""
    value = float(text)
    if not (value > 0.0 and math.isfinite(value)) or not 1 <= round(100.0 / value) <= 6667:
        raise argparse.ArgumentTypeError(
            f"{text!r} Hz is not a subscription rate "
            "(0.015 to 100 Hz: a period of 10 ms to 66.67 s)"
        )
    return value


# Get waypoints' from and to are one byte each on the wire.
_INDEX = int_in(0, 255, "waypoint index")


def register(sub: Any) -> None:
    p = sub.add_parser(
        "mcc",
        help="dummy Mission Control: send protocol commands to a robot",
        description="Talk to an ALTAR robot (or `altar serve-fake`) over the MCC protocol v1. "
        "Exit 0 on success, 1 when the robot refuses (the error code is named), 2 on usage, "
        "file or connection errors.",
    )
    p.add_argument(
        "--robot",
        type=address,
        metavar="HOST:PORT",
        help=f"the robot's MCC address, as for `altar dashboard` (default "
        f"{DEFAULT_HOST}:{DEFAULT_PORT})",
    )
    p.add_argument("--host", help=f"the robot's address (alias of --robot's HOST; {DEFAULT_HOST})")
    p.add_argument(
        "--port", type=port, help=f"the robot's port (alias of --robot's PORT; {DEFAULT_PORT})"
    )
    p.add_argument(
        "--timeout", type=seconds, default=5.0, help="seconds to wait for the robot (> 0)"
    )
    p.add_argument(
        "--tls",
        type=Path,
        metavar="DIR",
        help="mutual TLS with the key folder of `altar keys` (ca.crt + clients/NAME.*); the "
        "robot's certificate is checked for the name altar-robot",
    )
    p.add_argument(
        "--tls-name",
        default="mcc",
        metavar="NAME",
        help="client certificate to present, DIR/clients/NAME.crt (default mcc)",
    )
    msub = p.add_subparsers(dest="mcc_command", metavar="COMMAND", required=True)

    wp = msub.add_parser("waypoint", help="add, clear or list waypoints")
    wsub = wp.add_subparsers(dest="waypoint_command", metavar="ACTION", required=True)
    add = wsub.add_parser("add", help="append one waypoint")
    add.add_argument("lat", type=any_float, help="latitude, decimal degrees, north positive")
    add.add_argument("lon", type=any_float, help="longitude, decimal degrees, east positive")
    add.set_defaults(func=_runner(_waypoint_add))
    clr = wsub.add_parser("clear", help="empty the robot's waypoint list")
    clr.set_defaults(func=_runner(_waypoint_clear))
    lst = wsub.add_parser("list", help="print waypoints as CSV (n,lat,lon; n is 1-based)")
    lst.add_argument(
        "--from", dest="from_index", type=_INDEX, default=0, help="first, 1-based (0..255)"
    )
    lst.add_argument(
        "--to", dest="to_index", type=_INDEX, default=0, help="last (0 = to the end; 0..255)"
    )
    lst.set_defaults(func=_runner(_waypoint_list))

    route = msub.add_parser(
        "route",
        help="send a whole route file",
        description="FILE: CSV with a lat,lon header, or TOML with waypoints_geo = [[lat, lon]].",
    )
    rsub = route.add_subparsers(dest="route_command", metavar="ACTION", required=True)
    send = rsub.add_parser(
        "send",
        help="clear, add every waypoint, read back and verify (all or nothing)",
        description="Validates every line first; refuses while the robot is in auto unless "
        "--force (which sets manual first); on any failure clears the list again and names "
        "the waypoint that failed.",
    )
    send.add_argument("file", type=Path, help="route file (.csv or .toml)")
    send.add_argument("--force", action="store_true", help="set manual first if in auto")
    send.add_argument("--start", action="store_true", help="set auto once the route is in")
    send.set_defaults(func=_runner(_route_send))

    run = msub.add_parser(
        "run",
        help="drive a whole route: send it, start auto, follow it to the end",
        description="Sends ROUTE (as `route send`: all or nothing, verified), sets auto and "
        "stays connected so the robot's link stays alive, printing progress on stderr "
        "(segment i/N, % of the route's length, ETA; a bar on a terminal). Finished means "
        "Guidance bit2 (route active) cleared in auto, then standstill. Ctrl-C sends Abort. "
        "Exit 0 finished; 1 the robot refused (e.g. auto without calibration or RTK) or the "
        "run was interrupted (Abort, manual drive, mode set by another MCC); 2 usage, file or "
        "connection errors; 3 failsafe stop (the system error is named); 4 link lost or the "
        "robot restarted (system error 0x09).",
    )
    run.add_argument("file", type=Path, metavar="ROUTE", help="route file (.csv or .toml)")
    run.add_argument("--force", action="store_true", help="set manual first if in auto")
    run.add_argument(
        "--hz",
        type=_rate_hz,
        default=5.0,
        help="Guidance and Differential status rate (default 5 Hz)",
    )
    run.add_argument(
        "--status-timeout",
        type=positive_float,
        default=3.0,
        metavar="S",
        help="no Guidance status for S seconds means the link is lost (default 3)",
    )
    run.add_argument(
        "--progress-every",
        type=positive_float,
        default=10.0,
        metavar="S",
        help="without a terminal: a progress line every S seconds and per segment (default 10)",
    )
    run.set_defaults(func=_runner(_run))

    mode = msub.add_parser("mode", help="get or set the operation mode")
    modesub = mode.add_subparsers(dest="mode_command", metavar="ACTION", required=True)
    mget = modesub.add_parser("get", help="print auto, manual or calibrate")
    mget.set_defaults(func=_runner(_mode_get))
    mset = modesub.add_parser("set", help="auto (1), manual (2) or calibrate (3)")
    mset.add_argument("mode", choices=sorted(MODES_BY_NAME))
    mset.set_defaults(func=_runner(_mode_set))

    ab = msub.add_parser("abort", help="stop the vehicle at once (mode becomes manual)")
    ab.set_defaults(func=_runner(_abort))

    dr = msub.add_parser(
        "drive",
        help="manual drive: V m/s, W rad/s (CCW positive)",
        description="Sends Set differential; with --for, repeats it at 10 Hz so the dead-man "
        "(0.5 s) stays fed, then sends 0 0.",
    )
    dr.add_argument("v", type=any_float, help="linear speed, m/s (|V| <= 2.59)")
    dr.add_argument("w", type=any_float, help="angular speed, rad/s (|W| <= 3.51)")
    dr.add_argument(
        "--for", dest="duration", type=_non_negative, default=0.0, help="seconds (default: once)"
    )
    dr.set_defaults(func=_runner(_drive))

    sb = msub.add_parser(
        "subscribe",
        help="print statuses as JSON lines",
        description='One JSON object per status: {"t": <unix s received>, "sensor": NAME, '
        "fields…}.",
    )
    sb.add_argument(
        "sensors",
        nargs="+",
        choices=list(SENSORS_BY_NAME),
        metavar="SENSOR",
        help=", ".join(SENSORS_BY_NAME),
    )
    sb.add_argument(
        "--hz",
        type=_rate_hz,
        default=1.0,
        help="rate, rounded to 10 ms periods: 0.015 to 100 Hz (default 1)",
    )
    sb.add_argument(
        "--count", type=_non_negative_int, default=0, help="stop after N statuses (0 = never)"
    )
    sb.set_defaults(func=_runner(_subscribe))

    lp = msub.add_parser(
        "log-position",
        help="append the robot's position to a route CSV",
        description="Appends lat,lon of the Pose status (centre of the vehicle) — or GPS where "
        "the robot has no Pose — to FILE (a lat,lon header is written to a new file).",
    )
    lp.add_argument("file", type=Path)
    lp.set_defaults(func=_runner(_log_position))


def _runner(
    action: Callable[[MccClient, argparse.Namespace], Awaitable[int]],
) -> Callable[[argparse.Namespace], int]:
    def run(args: argparse.Namespace) -> int:
        return asyncio.run(_session(action, args))

    return run


async def _session(
    action: Callable[[MccClient, argparse.Namespace], Awaitable[int]], args: argparse.Namespace
) -> int:
    try:
        args.host, args.port = robot_address(args)
        if args.mcc_command in ("route", "run"):
            args.points = read_route(args.file)  # before connecting: a bad file costs nothing
            if args.mcc_command == "run" and len(merged_route(args.points)) < 2:
                raise UsageError(f"{args.file}: a route to run needs at least two waypoints")
        if args.mcc_command == "log-position" and args.file.is_dir():
            raise UsageError(f"{args.file} is a directory, not a route file to append to")
        tls: dict[str, Any] = {}
        if args.tls is not None:
            from altar.tls import ROBOT_HOSTNAME, TlsError, client_context

            try:
                tls = {
                    "ssl": client_context(args.tls, args.tls_name),
                    "server_hostname": ROBOT_HOSTNAME,
                }
            except (TlsError, OSError) as e:  # ssl.SSLError is an OSError
                raise UsageError(f"--tls {args.tls}: {e}") from None
        # `run` holds the link for a whole route: a keep-alive well inside any link timeout.
        keepalive_s = 0.5 if args.mcc_command == "run" else 1.0
        client = await MccClient.connect(
            args.host, args.port, timeout_s=args.timeout, keepalive_s=keepalive_s, **tls
        )
    except UsageError as e:
        print(f"{PROG}: {e}", file=sys.stderr)
        return 2
    except TimeoutError:  # its str() is empty: say what timed out
        print(
            f"{PROG}: cannot connect to {args.host}:{args.port}: no connection within "
            f"--timeout {args.timeout:g} s",
            file=sys.stderr,
        )
        return 2
    except OSError as e:
        why = str(e) or type(e).__name__  # asyncio raises some without a message
        print(f"{PROG}: cannot connect to {args.host}:{args.port}: {why}", file=sys.stderr)
        return 2
    try:
        return await action(client, args)
    except CommandRefused as e:
        print(f"{PROG}: {e}", file=sys.stderr)
        return 1
    except UsageError as e:
        print(f"{PROG}: {e}", file=sys.stderr)
        return 2
    except TimeoutError:
        print(f"{PROG}: {args.host}:{args.port} did not answer in time", file=sys.stderr)
        return 2
    except (ConnectionLost, OSError) as e:
        print(f"{PROG}: connection to {args.host}:{args.port} lost: {e}", file=sys.stderr)
        return 4 if args.mcc_command == "run" else 2
    finally:
        await client.close()


# --------------------------------------------------------------------------- route files


def read_route(path: Path) -> list[tuple[float, float]]:
    """(lat, lon) pairs from a CSV (lat,lon header) or TOML (waypoints_geo) route file."""
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as e:
        raise UsageError(f"cannot read route file {path}: {e}") from None
    try:
        return parse_route(text, str(path), toml=path.suffix.lower() == ".toml")
    except RouteFileError as e:
        raise UsageError(str(e)) from None


# --------------------------------------------------------------------------- statuses as JSON


def _finite_or_none(value: float) -> float | None:
    return value if math.isfinite(value) else None


def status_fields(status: Status) -> dict[str, Any]:
    """A status as the JSON fields `altar mcc subscribe` prints (names as in the contract)."""
    s = status
    if isinstance(s, GpsStatus | AimStatus):
        return {"lat": s.lat_deg, "lon": s.lon_deg}
    if isinstance(s, MagnetometerStatus):
        return {"heading": s.heading_deg}
    if isinstance(s, BatteryStatus):
        return {"state": s.state, "remainingPower": s.remaining_percent}
    if isinstance(s, LocalisationStatus):
        return {"theta": s.theta_deg, "lat": s.lat_deg, "lon": s.lon_deg, "state": s.state}
    if isinstance(s, DifferentialStatus):
        return {"linearSpeed": s.linear_mps, "angularSpeed": s.angular_radps}
    if isinstance(s, GuidanceStatus):
        return {
            "mode": s.mode,
            "flags": s.flags,
            "segmentIndex": s.segment_index,
            "crossTrackError": s.cross_track_m,
            "distanceToTarget": s.distance_to_target_m,
        }
    if isinstance(s, DiagnosticsStatus):
        # v1.1 names; NaN (not known yet, no RTCM) prints as null so the line stays valid JSON.
        return {
            "gps_latency_s": _finite_or_none(s.gps_latency_s),
            "clock_offset_s": _finite_or_none(s.clock_offset_s),
            "correction_age_s": _finite_or_none(s.correction_age_s),
            "antenna_x_m": _finite_or_none(s.antenna_x_m),
            "antenna_y_m": _finite_or_none(s.antenna_y_m),
            "yaw_rate_scale": _finite_or_none(s.yaw_rate_scale),
            "speed_scale": _finite_or_none(s.speed_scale),
            "flags": s.flags,
            "suspect": s.suspect,
        }
    assert isinstance(s, PoseStatus)
    return {
        "lat": s.lat_deg,
        "lon": s.lon_deg,
        "heading": s.heading_deg,
        "speed": s.speed_mps,
        "positionMode": s.position_mode,
        "satellites": s.satellites,
    }


# --------------------------------------------------------------------------- subcommands


async def _waypoint_add(c: MccClient, args: argparse.Namespace) -> int:
    await c.add_waypoint(args.lat, args.lon)
    print("accepted")
    return 0


async def _waypoint_clear(c: MccClient, args: argparse.Namespace) -> int:
    await c.clear_waypoints()
    print("cleared")
    return 0


async def _waypoint_list(c: MccClient, args: argparse.Namespace) -> int:
    got = await c.get_waypoints(args.from_index, args.to_index)
    print("n,lat,lon")
    for n, (lat, lon) in enumerate(got.points, max(got.from_index, 1)):
        print(f"{n},{lat!r},{lon!r}")
    return 0


async def _route_send(c: MccClient, args: argparse.Namespace) -> int:
    points: list[tuple[float, float]] = args.points
    expected = await send_route(c, points, args.force)
    if expected is None:
        return 1
    if args.start:
        await c.set_mode(Mode.AUTO)
    merged = len(points) - len(expected)
    note = f" ({merged} merged into their predecessor, closer than 0.1 m)" if merged else ""
    print(f"route sent: {len(expected)} waypoints{note}" + ("; auto started" if args.start else ""))
    if args.start:
        print(LINK_LOSS_HINT, file=sys.stderr)
    return 0


async def _run(c: MccClient, args: argparse.Namespace) -> int:
    from altar.mission.runner import RunOptions, drive_route

    expected = await send_route(c, args.points, args.force)
    if expected is None:
        return 1
    print(f"route sent: {len(expected)} waypoints", file=sys.stderr)
    options = RunOptions(
        status_hz=args.hz, line_every_s=args.progress_every, status_timeout_s=args.status_timeout
    )
    return await drive_route(c, expected, options)


async def send_route(
    c: MccClient, points: list[tuple[float, float]], force: bool
) -> tuple[tuple[float, float], ...] | None:
    """Clear, add every point, read back and compare: the route as the robot holds it (close
    points merged), or None after printing why not (the robot's list is cleared again)."""
    if await c.get_mode() == Mode.AUTO:
        if not force:
            print(f"{PROG}: the robot is in auto; --force sets manual first", file=sys.stderr)
            return None
        await c.set_mode(Mode.MANUAL)
    await c.clear_waypoints()
    for i, (lat, lon) in enumerate(points, 1):
        try:
            await c.add_waypoint(lat, lon)
        except CommandRefused as e:
            await _clear_quietly(c)
            print(
                f"{PROG}: waypoint {i} ({lat!r}, {lon!r}) refused: 0x{e.code:02X} {e.meaning}; "
                "the robot's list was cleared",
                file=sys.stderr,
            )
            return None
    expected = tuple(merged_route(points))
    got = await c.get_waypoints(1, 0)
    if got.points != expected:
        await _clear_quietly(c)
        bad = next(
            (i for i, (a, b) in enumerate(zip(got.points, expected, strict=False), 1) if a != b),
            min(len(got.points), len(expected)) + 1,
        )
        print(
            f"{PROG}: read-back differs from the file at waypoint {bad} (robot holds "
            f"{len(got.points)}, expected {len(expected)}); the robot's list was cleared",
            file=sys.stderr,
        )
        return None
    return expected


async def _clear_quietly(c: MccClient) -> None:
    try:
        await c.clear_waypoints()
    except CommandRefused as e:
        print(f"{PROG}: clearing after the failure was refused too: {e}", file=sys.stderr)


async def _mode_get(c: MccClient, args: argparse.Namespace) -> int:
    mode = await c.get_mode()
    print(MODE_NAMES.get(Mode(mode), str(mode)) if mode in (1, 2, 3) else str(mode))
    return 0


async def _mode_set(c: MccClient, args: argparse.Namespace) -> int:
    await c.set_mode(MODES_BY_NAME[args.mode])
    print(f"mode {args.mode}")
    if MODES_BY_NAME[args.mode] == Mode.AUTO:
        print(LINK_LOSS_HINT, file=sys.stderr)
    return 0


#: This command disconnects when done, and a robot in auto treats a controlling MCC that is
#: gone for its link timeout as lost (docs/safety.md).
LINK_LOSS_HINT = (
    "note: this MCC disconnects now; a robot with link_loss = hold stops after its link "
    "timeout (5 s) — `altar mcc run ROUTE` keeps the link for the whole route; or keep a "
    "session open (e.g. `altar mcc subscribe guidance --hz 1`), or run the robot with "
    "link_loss = continue"
)


async def _abort(c: MccClient, args: argparse.Namespace) -> int:
    await c.abort()
    print("aborted")
    return 0


async def _drive(c: MccClient, args: argparse.Namespace) -> int:
    await c.drive(args.v, args.w)
    if args.duration > 0:
        start = time.monotonic()
        n = 1
        while (elapsed := time.monotonic() - start) < args.duration:
            await asyncio.sleep(max(0.0, min(n * 0.1, args.duration) - elapsed))
            if time.monotonic() - start >= args.duration:
                break
            await c.drive(args.v, args.w)
            n += 1
        await c.drive(0.0, 0.0)
    print("driven")
    return 0


async def _subscribe(c: MccClient, args: argparse.Namespace) -> int:
    if args.count < 0:
        raise UsageError(f"--count {args.count} is negative")
    sensors = list(dict.fromkeys(SENSORS_BY_NAME[s] for s in args.sensors))
    for sensor in sensors:
        await c.subscribe(sensor, hz=args.hz)
    errors = asyncio.create_task(_print_system_errors(c))
    try:
        n = 0
        async for item in c.statuses():
            record = {"t": item.t_unix_s, "sensor": SENSOR_NAMES[item.status.SENSOR]}
            record.update(status_fields(item.status))
            print(json.dumps(record), flush=True)
            n += 1
            if args.count and n >= args.count:
                return 0
    finally:
        errors.cancel()
    raise ConnectionLost("the robot closed the connection")


async def _print_system_errors(c: MccClient) -> None:
    """System errors the robot broadcasts, as JSON lines on stderr (stdout is statuses only)."""
    async for code in c.system_errors():
        record = {"t": time.time(), "system_error": code, "meaning": system_error_meaning(code)}
        print(json.dumps(record), file=sys.stderr, flush=True)


async def _first_position(c: MccClient, sensor: SensorId, timeout_s: float) -> Status | None:
    try:
        await c.subscribe(sensor, period_ticks=1)
    except CommandRefused as e:
        if e.code in (ResponseCode.UNKNOWN_SENSOR, ResponseCode.NOT_SUPPORTED):
            return None
        raise

    async def first() -> Status | None:
        async for item in c.statuses():
            if sensor == item.status.SENSOR:
                return item.status
        return None

    try:
        return await asyncio.wait_for(first(), timeout_s)
    except TimeoutError:
        return None
    finally:
        await c.cancel(sensor)


async def _log_position(c: MccClient, args: argparse.Namespace) -> int:
    source = "pose"
    status = await _first_position(c, SensorId.POSE, min(2.0, args.timeout))
    if status is None:
        source = "gps"
        status = await _first_position(c, SensorId.GPS, args.timeout)
    if not isinstance(status, PoseStatus | GpsStatus):
        print(f"{PROG}: the robot sent no Pose or GPS status", file=sys.stderr)
        return 1
    path: Path = args.file
    try:
        new = not path.exists() or path.stat().st_size == 0
        with path.open("a", encoding="utf-8") as f:
            if new:
                f.write("lat,lon\n")
            f.write(f"{status.lat_deg!r},{status.lon_deg!r}\n")
    except OSError as e:
        raise UsageError(f"cannot append to {path}: {e}") from None
    print(json.dumps({"lat": status.lat_deg, "lon": status.lon_deg, "source": source}))
    return 0
