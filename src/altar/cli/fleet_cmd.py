"""`altar fleet sim`: a team of robots working one field in the simulator (docs/fleet.md)."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

from altar.cli.sim_cmd import plot_dir_problem


def register(sub: Any) -> None:
    p = sub.add_parser(
        "fleet",
        help="a team of robots on one field: the supervisor in simulation",
        description="A team of robots working one field under one supervisor (docs/fleet.md).",
    )
    fsub = p.add_subparsers(dest="fleet_command", metavar="SUBCOMMAND")
    # sim: in one process; run: over the network, as Mission Control
    s = fsub.add_parser(
        "sim",
        help="simulate a fleet scenario: one world, N vehicles and onboard chains, the supervisor",
        description=(
            "Run a fleet scenario in one process: one world with N vehicles (each the simulator's "
            "dynamics and sensors), N onboard chains (the same as altar sim) and the fleet "
            "supervisor. The scenario is a field scenario (docs/field.md) with [fleet] robots = N "
            "or [[robots]] entries (name, start, optional [robot]) and optional robot-aimed "
            "[faults]. Figures come from the true trajectories: the field's coverage over all "
            "robots and the fleet's (time, smallest centre-to-centre distance, contacts, holds, "
            "reassigned rows, per robot). Exit 0 when the field was finished, 3 when it was not "
            "(duration limit, every robot down), 2 for a bad scenario or option."
        ),
    )
    s.add_argument("--scenario", metavar="FILE", required=True, help="fleet scenario TOML")
    s.add_argument("--json", action="store_true", help="print the figures as one JSON object")
    s.add_argument(
        "--log-dir",
        metavar="DIR",
        help="write one trajectory CSV per robot (NAME.csv, the simulation contract's columns "
        "with working) into DIR (created if missing)",
    )
    s.add_argument(
        "--plot",
        metavar="DIR",
        help="write coverage.png (the team's coverage) and paths.png (each robot's path in its "
        "own colour) into DIR (created if missing)",
    )
    s.set_defaults(func=run_sim)
    _register_run(fsub)
    p.set_defaults(func=lambda args: _no_sub(p))


def _robot_address(text: str) -> tuple[str, str, int]:
    """NAME=HOST:PORT."""
    from altar.cli.argtypes import address

    name, sep, rest = text.partition("=")
    if not sep or not name or not name.replace("-", "").replace("_", "").isalnum():
        raise argparse.ArgumentTypeError(
            f"{text!r} is not NAME=HOST:PORT (a name of letters, digits, - and _)"
        )
    host, port = address(rest)
    return name, host, port


def _register_run(fsub: Any) -> None:
    from altar.cli.argtypes import non_negative_float, positive_float, seconds
    from altar.cli.field_cmd import FORMATS_HELP

    r = fsub.add_parser(
        "run",
        help="the supervisor as a Mission Control: drive a team of robots over one field",
        description=(
            "Plan FIELD as `altar field plan` would, connect to every robot over the ALTAR "
            "protocol (one connection each, mutual TLS with --tls), take control with an empty "
            "route and drive the team with the fleet supervisor: each robot is sent its share "
            "of the work piece by piece (Add waypoint, then Set mode 1), robots are kept apart "
            "by the supervisor's zone reservation, and a robot whose link is lost or that "
            "reports a failsafe stop or a restart is down: its work goes to the others. "
            "Progress on stderr. Ctrl-C sends Abort to every robot. Exit 0 when the field is "
            "done; 1 when the run was aborted (Ctrl-C, a command a robot refused, a robot taken "
            "out of auto by someone else) or a robot is in auto without --force; 2 for a bad "
            "option, field or key folder, or a robot that cannot be reached; 3 when the field "
            "cannot be finished (every robot down, a robot that reports no position, no robot "
            "advancing for --stall-timeout)."
        ),
    )
    r.add_argument(
        "--field", type=Path, required=True, metavar="FIELD", help=f"field file ({FORMATS_HELP})"
    )
    r.add_argument("--width", type=float, required=True, metavar="W", help="working width (m)")
    r.add_argument(
        "--headland-passes",
        type=int,
        metavar="N",
        help="headland passes (default: the fewest whose turns fit inside the boundary)",
    )
    r.add_argument(
        "--angle",
        default="auto",
        metavar="DEG|auto",
        help="row direction, degrees clockwise from true north (default auto: fewest rows)",
    )
    r.add_argument(
        "--pattern",
        default="auto",
        metavar="P",
        help="boustrophedon, snake, skip:K or auto (default), as altar field plan",
    )
    r.add_argument("--part", type=int, metavar="N", help="which polygon of a multi-polygon file")
    r.add_argument(
        "--max-distance",
        type=positive_float,
        metavar="M",
        help="the robots' max_waypoint_distance_m (default: robot.toml's default)",
    )
    r.add_argument(
        "--robot",
        action="append",
        type=_robot_address,
        required=True,
        metavar="NAME=HOST:PORT",
        help="a robot of the team and its MCC address (repeat for each robot)",
    )
    r.add_argument(
        "--tls",
        type=Path,
        metavar="DIR",
        help="mutual TLS with the key folder of `altar keys` (ca.crt + clients/NAME.*); each "
        "robot's certificate is checked for the name altar-robot",
    )
    r.add_argument(
        "--tls-name",
        default="mcc",
        metavar="NAME",
        help="client certificate to present, DIR/clients/NAME.crt (default mcc)",
    )
    r.add_argument(
        "--min-separation",
        type=positive_float,
        default=2.5,
        metavar="M",
        help="smallest centre-to-centre distance between robots (default 2.5 m)",
    )
    r.add_argument(
        "--margin",
        type=non_negative_float,
        default=0.5,
        metavar="M",
        help="how far a robot may be off its path (default 0.5 m; docs/fleet.md)",
    )
    r.add_argument(
        "--timeout", type=seconds, default=5.0, help="seconds to wait for each connection (> 0)"
    )
    r.add_argument(
        "--hz", type=positive_float, default=5.0, help="Pose and Guidance status rate (default 5)"
    )
    r.add_argument(
        "--status-timeout",
        type=seconds,
        default=3.0,
        metavar="S",
        help="no Guidance status from a robot for S seconds: its link is lost (default 3)",
    )
    r.add_argument(
        "--stall-timeout",
        type=seconds,
        default=120.0,
        metavar="S",
        help="no robot advancing for S seconds: the field cannot be finished (default 120)",
    )
    r.add_argument(
        "--progress-every",
        type=seconds,
        default=10.0,
        metavar="S",
        help="a progress line on stderr every S seconds (default 10)",
    )
    r.add_argument("--force", action="store_true", help="set manual first on a robot in auto")
    r.add_argument(
        "--json", action="store_true", help="print the run's figures as one JSON object at the end"
    )
    r.set_defaults(func=run_net)


def _run_fail(message: str) -> int:
    print(f"altar fleet run: {message}", file=sys.stderr)
    return 2


def run_net(args: argparse.Namespace) -> int:
    import asyncio

    from altar.cli.field_cmd import _request
    from altar.field.boundary import FieldError
    from altar.field.plan import PlanError, plan_field
    from altar.fieldwork.files import load_local_field
    from altar.fleet.mcc import FleetMcc, FleetRunParams
    from altar.fleet.supervisor import FleetParams
    from altar.fleetwork.netrun import NetOptions, RobotAddress, RunFigures, drive_fleet
    from altar.vehicle.params import ROBUROC4

    names = [n for n, _, _ in args.robot]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        return _run_fail(f"--robot {dup[0]}: the name is given twice")
    addrs = [(h, p) for _, h, p in args.robot]
    same = sorted({a for a in addrs if addrs.count(a) > 1})
    if same:
        return _run_fail(f"--robot: two robots at {same[0][0]}:{same[0][1]}")
    tls: dict[str, Any] = {}
    if args.tls is not None:
        from altar.tls import ROBOT_HOSTNAME, TlsError, client_context

        try:
            tls = {
                "ssl": client_context(args.tls, args.tls_name),
                "server_hostname": ROBOT_HOSTNAME,
            }
        except (TlsError, OSError) as e:  # ssl.SSLError is an OSError
            return _run_fail(f"--tls {args.tls}: {e}")
    try:
        local = load_local_field(args.field, args.part)
        print(
            f"altar fleet run: planning {args.field} ({local.area_m2 / 1e4:.2f} ha)…",
            file=sys.stderr,
        )
        plan = plan_field(local.polygon, _request(args, None), ROBUROC4)
    except (FieldError, PlanError) as e:
        return _run_fail(str(e))
    try:
        params = FleetParams(min_separation_m=args.min_separation, margin_m=args.margin)
        run_params = FleetRunParams(
            status_timeout_s=args.status_timeout, stall_s=args.stall_timeout
        )
    except ValueError as e:
        return _run_fail(str(e))
    options = NetOptions(
        timeout_s=args.timeout,
        status_hz=args.hz,
        force=args.force,
        progress_every_s=args.progress_every,
        **tls,
    )

    def make(order: list[str], t0: float) -> FleetMcc:
        return FleetMcc(plan, order, ROBUROC4, local.frame, params, run_params, t_s=t0)

    def on_end(m: FleetMcc, f: RunFigures) -> None:
        if args.json:
            print(json.dumps(run_figures(m, f)))

    robots = [RobotAddress(n, h, p) for n, h, p in args.robot]
    return asyncio.run(drive_fleet(robots, make, options, on_end))


def run_figures(m: Any, f: Any) -> dict[str, Any]:
    """`altar fleet run --json`: the run's ending and the fleet's figures."""
    sup = m.supervisor
    holds, hold_s = sup.holds() if sup is not None else (0, 0.0)
    t_done = None if m.finished_s is None or f.code != 0 else m.finished_s - m.started_s
    return {
        "exit": f.code,
        "message": f.message,
        "robots": len(m.names),
        "rows": m.rows_total,
        "rows_done": m.rows_done(),
        "time_s": t_done,
        "holds": holds,
        "hold_time_s": hold_s,
        "reassigned_rows": sup.reassigned_rows if sup is not None else 0,
        "steps": m.steps,
        "commands": m.sends,
        "wall_s": f.wall_s,
        "cpu_s": f.cpu_s,
        "per_robot": [
            {
                "name": r.name,
                "rows": r.rows,
                "driven_m": r.driven_m,
                "finished": r.finished,
                "down": r.down,
                "waypoints": r.waypoints_sent,
                # What it was sent: lat/lon, and each segment's kind (field accounting).
                "route": [list(m.frame.to_latlon(x, y)) for x, y in r.sent],
                "kinds": list(r.sent_kinds),
            }
            for r in m.robots()
        ],
    }


def _no_sub(p: argparse.ArgumentParser) -> int:
    p.print_help()
    return 2


def _fail(message: str) -> int:
    print(f"altar fleet sim: {message}", file=sys.stderr)
    return 2


def run_sim(args: argparse.Namespace) -> int:
    for opt, value in (("--plot", args.plot), ("--log-dir", args.log_dir)):
        if value and (problem := plot_dir_problem(opt, value)):
            return _fail(problem)
    from altar.fleetwork.scenario import load_fleet_scenario
    from altar.sim.scenario import ScenarioError

    try:
        fs = load_fleet_scenario(args.scenario)
    except ScenarioError as e:
        return _fail(str(e))
    from altar.fleet.supervisor import Supervisor
    from altar.fleetwork.report import fleet_report
    from altar.fleetwork.run import simulate_fleet

    total_rows = len(fs.base.field_run.plan.rows) if fs.base.field_run is not None else 0

    def progress(t: float, sup: Supervisor) -> None:
        done = sum(1 for r in sup.robots.values() if r.done)
        down = sum(1 for r in sup.robots.values() if r.down)
        print(
            f"altar fleet sim: t = {t:.0f} s, {done}/{len(sup.robots)} robots done"
            + (f", {down} down" if down else "")
            + f" ({total_rows} rows)",
            file=sys.stderr,
        )

    result = simulate_fleet(fs, progress=progress)
    report, cov = fleet_report(result)
    if args.log_dir:
        out = Path(args.log_dir)
        try:
            out.mkdir(parents=True, exist_ok=True)
            for rr in result.runs:
                rr.trajectory.write_csv(out / f"{rr.name}.csv")
        except OSError as e:
            return _fail(f"--log-dir {args.log_dir}: {e.strerror or e}")
    if args.plot:
        try:
            _plots(result, cov, args.plot)
        except OSError as e:
            return _fail(f"--plot {args.plot}: {e.strerror or e}")
    if args.json:
        print(json.dumps(report))
    else:
        _print(report)
    if result.time_s is None:
        print(
            "altar fleet sim: the field was not finished "
            f"(duration limit {fs.base.duration_limit_s:g} s, or every robot down)",
            file=sys.stderr,
        )
        return 3
    return 0


def _plots(result: Any, cov: Any, directory: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from altar.fieldwork.plots import write_coverage_plot

    plan = result.scenario.base.field_run.plan
    xs: list[float] = []
    ys: list[float] = []
    for rr in result.runs:
        xs += [*rr.trajectory.x, math.nan]
        ys += [*rr.trajectory.y, math.nan]
    write_coverage_plot(plan, cov, directory, (xs, ys))
    fig, ax = plt.subplots(figsize=(10, 10))
    bx, by = plan.field.exterior.xy
    ax.plot(bx, by, color="k", lw=1.0)
    for hole in plan.field.interiors:
        hx, hy = hole.xy
        ax.plot(hx, hy, color="k", lw=1.0)
    for rr in result.runs:
        ax.plot(rr.trajectory.x, rr.trajectory.y, lw=0.8, label=rr.name)
    ax.set_aspect("equal")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.legend(loc="best", fontsize="small")
    ax.set_title(f"{len(result.runs)} robots: each one's true path")
    fig.savefig(Path(directory) / "paths.png", dpi=120)
    plt.close(fig)


def _print(r: dict[str, Any]) -> None:
    f, fl = r["field"], r["fleet"]
    t = fl["time_s"]
    sep = fl["min_separation_m"]
    done = f"done in {t:.1f} s" if t is not None else "NOT finished"
    print(f"fleet of {fl['robots']}: field {done}")
    print(
        f"  coverage {100 * f['coverage_ratio']:.2f} %, skipped {f['skipped_m2']:.2f} m²,"
        f" overlap {f['overlap_pp']:+.2f} pp, body outside {f['outside_m2']:.3f} m²,"
        f" crop trodden {f['crop_trodden_m2']:.2f} m²"
    )
    print(
        f"  min separation {'n/a' if sep is None else format(sep, '.2f') + ' m'},"
        f" contacts {fl['contacts']}, holds {fl['holds']} ({fl['hold_time_s']:.1f} s),"
        f" reassigned rows {fl['reassigned_rows']}"
    )
    for p in fl["per_robot"]:
        state = "finished" if p["finished"] else (p["stopped"] or "not finished")
        print(
            f"    {p['name']}: {p['rows']} rows, {p['distance_m']:.0f} m,"
            f" working {p['work_time_s']:.0f} s, {state}"
        )


__all__ = ["register", "run_figures", "run_net", "run_sim"]
