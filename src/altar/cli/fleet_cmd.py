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
    p.set_defaults(func=lambda args: _no_sub(p))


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


__all__ = ["register", "run_sim"]
