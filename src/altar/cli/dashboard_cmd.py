"""`altar dashboard`: web mission control for one robot or a fleet (docs/dashboard.md)."""

from __future__ import annotations

import argparse
import asyncio
import math
import sys
from pathlib import Path
from typing import Any

DEFAULT_LISTEN = "127.0.0.1:8080"


def register(sub: Any) -> None:
    p = sub.add_parser(
        "dashboard",
        help="web mission control: live map, route editing, telemetry and abort in a browser",
        description=(
            "Connects to a robot as an MCC client (protocol v1, docs/protocol.md) and serves one "
            "web page: a map of the field in local metres with the route, the vehicle and its "
            "trail; mode, RTK, battery, speeds and cross-track panels; route editing, mode "
            "changes, hold-to-drive and an always-visible Abort. The page needs no internet. "
            "The link to the robot reconnects with backoff; the page is served at once. "
            "With several --robot NAME=HOST:PORT it is a fleet view: one link per robot, a "
            "robot list, every robot on one map in its own colour, the controls aimed at the "
            "selected robot, and one Abort for the whole fleet. Stop with Ctrl-C."
        ),
    )
    p.add_argument(
        "--robot",
        required=True,
        action="append",
        metavar="[NAME=]HOST:PORT",
        help="a robot's MCC address (e.g. 127.0.0.1:7310 for `altar robot` or serve-fake); "
        "repeat with NAME=HOST:PORT for a fleet, as `altar fleet run --robot` takes them "
        "(names: letters, digits, - and _)",
    )
    p.add_argument(
        "--listen",
        default=DEFAULT_LISTEN,
        metavar="HOST:PORT",
        help=f"where the web page is served (default {DEFAULT_LISTEN}; port 0 = any free). "
        "The page has no login: a non-loopback address is refused unless --insecure.",
    )
    p.add_argument(
        "--insecure",
        action="store_true",
        help="serve the page on a non-loopback address (anyone who reaches it can drive the "
        "robot with this dashboard's MCC certificate)",
    )
    p.add_argument(
        "--origin",
        metavar="LAT,LON",
        help="origin of the map's local metres (default: the robot's first waypoint, else its "
        "first pose)",
    )
    p.add_argument(
        "--tls",
        type=Path,
        metavar="DIR",
        help="mutual TLS to the robot with the key folder of `altar keys` (docs/security.md)",
    )
    p.add_argument(
        "--tls-name",
        default="mcc",
        metavar="NAME",
        help="client certificate to present, DIR/clients/NAME.crt (default mcc)",
    )
    p.add_argument(
        "--field",
        metavar="FILE",
        help="a field file to show at start (GeoJSON, KML, WKT, ISOXML); the page can load "
        "another, plan it and send the route (docs/dashboard.md)",
    )
    p.add_argument(
        "--width",
        type=float,
        metavar="M",
        help="with --field: plan it at start with this implement width (the page's planner, "
        "other settings auto), so coverage is painted by robot from the first pose",
    )
    p.add_argument(
        "--geofence",
        metavar="FIELD",
        help="draw this field file as the robot's geofence (as `altar robot --geofence` loads it; "
        "the dashboard cannot read the robot's fence over the protocol)",
    )
    p.add_argument(
        "--geofence-margin",
        type=float,
        default=None,
        metavar="M",
        help="the margin the robot applies to --geofence (default 0.5 m, as altar robot)",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from altar.dashboard.app import Dashboard
    from altar.dashboard.fieldview import PlanForm
    from altar.dashboard.fleetview import check_fleet, parse_robot
    from altar.dashboard.serve import parse_hostport, parse_latlon, serve

    try:
        robots = [parse_robot(text) for text in args.robot]
        check_fleet(robots)
        listen = parse_hostport(args.listen, "--listen")
        from altar.tls import is_loopback

        if not (is_loopback(listen[0]) or args.insecure):
            raise ValueError(
                f"--listen {args.listen}: the page has no login, so anyone who can reach "
                "that address could drive the robot; serve it on 127.0.0.1 (and tunnel it, "
                "e.g. ssh -L) or pass --insecure"
            )
        origin = parse_latlon(args.origin, "--origin") if args.origin else None
        tls: dict[str, Any] = {}
        if args.tls is not None:
            from altar.tls import ROBOT_HOSTNAME, TlsError, client_context

            try:
                tls = {"ssl": client_context(args.tls, args.tls_name)}
            except (TlsError, OSError) as e:  # ssl.SSLError is an OSError
                raise ValueError(f"--tls {args.tls}: {e}") from None
            tls["server_hostname"] = ROBOT_HOSTNAME
        fence = None
        if args.geofence_margin is not None and not args.geofence:
            raise ValueError("--geofence-margin needs --geofence FIELD")
        if args.geofence:
            from altar.field.fence import DEFAULT_GEOFENCE_MARGIN_M
            from altar.fieldwork.fence import load_geofence

            margin = args.geofence_margin
            fence = load_geofence(
                args.geofence, DEFAULT_GEOFENCE_MARGIN_M if margin is None else margin
            )
        if args.width is not None:
            if not args.field:
                raise ValueError("--width needs --field FILE")
            if not (math.isfinite(args.width) and args.width > 0):
                raise ValueError(f"--width {args.width!r} must be a positive number of metres")
        field_text = None
        if args.field:
            try:
                field_text = Path(args.field).read_text(encoding="utf-8-sig")
            except (OSError, UnicodeDecodeError) as e:
                raise ValueError(f"--field {args.field}: cannot read: {e}") from None
    except ValueError as e:  # FieldError is one
        print(f"altar dashboard: {e}", file=sys.stderr)
        return 2
    dashboard = Dashboard(robots=robots, origin=origin, **tls)
    if fence is not None:
        dashboard.set_geofence(fence)
    if field_text is not None:
        try:
            first = dashboard.fields.load_field(field_text, args.field, dashboard.telemetry.frame)
            if args.width is not None:
                form = PlanForm(width_m=args.width)
                dashboard.set_plan(dashboard.fields.plan_field(form))
        except ValueError as e:  # FieldError and PlanError are ones
            print(f"altar dashboard: {e}", file=sys.stderr)
            return 2
        dashboard.telemetry.ensure_frame(*first)
    shown = ", ".join(r.address if len(robots) == 1 else f"{r.name} {r.address}" for r in robots)

    def ready(url: str) -> None:
        print(f"altar dashboard: {url} (robot{'s' * (len(robots) > 1)} {shown})", flush=True)

    try:
        return asyncio.run(serve(dashboard, *listen, ready))
    except OSError as e:
        print(f"altar dashboard: {e}", file=sys.stderr)
        return 2
