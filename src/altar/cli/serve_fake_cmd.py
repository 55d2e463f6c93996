"""`altar serve-fake`: the MCC server in front of the in-memory robot, to try an MCC alone."""

from __future__ import annotations

import argparse
import asyncio
import dataclasses
import logging
import ssl
import sys
import time
from pathlib import Path
from typing import Any

from altar.cli.argtypes import lat_lon, listen_address, positive_float, positive_int
from altar.fake_robot import FakeRobot, FakeRobotParams
from altar.server import DEFAULT_HOST, DEFAULT_PORT, MccServer


def register(sub: Any) -> None:
    p = sub.add_parser(
        "serve-fake",
        help="run the MCC server with an in-memory robot",
        description="Listens for MCC clients (protocol v1, docs/protocol.md) and answers them from "
        "an in-memory robot: waypoints with the contract's route semantics, modes, a vehicle "
        "that moves when driven (manually or in auto along the route). Stop with Ctrl-C.",
    )
    p.add_argument(
        "--listen",
        type=listen_address,
        default=(DEFAULT_HOST, DEFAULT_PORT),
        metavar="HOST:PORT",
        help=f"address to listen on (default {DEFAULT_HOST}:{DEFAULT_PORT}; port 0 = any free)",
    )
    p.add_argument(
        "--start",
        type=lat_lon,
        metavar="LAT,LON",
        help="where the vehicle stands (default Aalborg)",
    )
    p.add_argument(
        "--origin",
        type=lat_lon,
        metavar="LAT,LON",
        help="configured mission origin (default: the first waypoint added)",
    )
    p.add_argument(
        "--max-distance",
        type=positive_float,
        default=2000.0,
        help="largest waypoint distance from the mission origin, m (default 2000)",
    )
    p.add_argument(
        "--capacity", type=positive_int, default=65_535, help="waypoint list capacity (≥ 1)"
    )
    p.add_argument(
        "--uncalibrated",
        action="store_true",
        help="start without a heading calibration (auto is refused until mode 3 ran)",
    )
    p.add_argument(
        "--time-scale",
        type=positive_float,
        default=1.0,
        help="robot seconds per wall second (statuses come this much faster)",
    )
    p.add_argument(
        "--tls",
        type=Path,
        metavar="DIR",
        help="serve mutual TLS with the robot certificate of the key folder DIR (`altar keys "
        "init DIR`); only clients with a certificate of its CA get through the handshake",
    )
    p.add_argument(
        "--allow-client",
        action="append",
        metavar="NAME",
        help="with --tls: accept only these client names (certificate CN; repeatable)",
    )
    p.add_argument(
        "--insecure",
        action="store_true",
        help="allow listening on a non-loopback address without TLS (anyone reaching it can "
        "read and command the robot)",
    )
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    # The server's warnings (refused TLS clients) on stderr, as `altar robot` shows them.
    logging.basicConfig(
        level=logging.WARNING, format="%(asctime)s %(levelname)s %(name)s: %(message)s"
    )
    host, port = args.listen
    try:
        params = FakeRobotParams(
            origin=args.origin,
            max_distance_m=args.max_distance,
            capacity=args.capacity,
            calibrated=not args.uncalibrated,
        )
        if args.start:
            lat, lon = args.start
            params = dataclasses.replace(params, start_lat_deg=lat, start_lon_deg=lon)
        context = _tls_context(args, host)
    except ValueError as e:
        print(f"altar serve-fake: {e}", file=sys.stderr)
        return 2
    return asyncio.run(_serve(host, port, params, args.time_scale, context))


def _tls_context(args: argparse.Namespace, host: str) -> ssl.SSLContext | None:
    from altar.tls import TlsError, require_tls_for, server_context

    require_tls_for(host, args.tls, args.insecure)
    if args.tls is None:
        if args.allow_client:
            raise ValueError("--allow-client needs --tls DIR")
        return None
    allowed = frozenset(args.allow_client) if args.allow_client else None
    try:
        return server_context(args.tls, allowed)
    except (TlsError, OSError) as e:  # ssl.SSLError is an OSError
        raise ValueError(f"--tls {args.tls}: {e}") from None


async def _serve(
    host: str,
    port: int,
    params: FakeRobotParams,
    scale: float,
    context: ssl.SSLContext | None = None,
) -> int:
    t0 = time.monotonic()

    def clock() -> float:
        return (time.monotonic() - t0) * scale

    robot = FakeRobot(params, clock=clock)
    server = MccServer(robot, host, port, clock=clock, time_scale=scale, ssl=context)
    try:
        await server.start()
    except OSError as e:
        print(f"altar serve-fake: cannot listen on {host}:{port}: {e}", file=sys.stderr)
        return 2
    mode = " (mutual TLS)" if context is not None else ""
    print(f"altar serve-fake: listening on {host}:{server.port}{mode}", flush=True)
    try:
        await server.serve_forever()
    except asyncio.CancelledError:
        pass
    finally:
        await server.close()
    return 0
