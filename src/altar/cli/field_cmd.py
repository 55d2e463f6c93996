"""`altar field plan` and `altar field cover`: plan a field into rows and headland turns, and
account for the coverage of a driven trajectory (docs/field.md)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from altar.cli.argtypes import directory, positive_float
from altar.field.boundary import FieldError
from altar.field.plan import PlanError, PlanRequest

FORMATS_HELP = "GeoJSON, KML, WKT (lon lat) or ISOXML TASKDATA.XML"


def _add_plan_options(p: Any) -> None:
    p.add_argument("field", type=Path, help=f"field boundary file ({FORMATS_HELP})")
    p.add_argument("--width", type=float, required=True, metavar="W", help="working width (m)")
    p.add_argument(
        "--headland-passes",
        type=int,
        metavar="N",
        help="headland passes (default: the fewest whose turns fit inside the boundary)",
    )
    p.add_argument(
        "--angle",
        default="auto",
        metavar="DEG|auto",
        help="row direction, degrees clockwise from true north; auto (default): fewest rows, "
        "hence fewest turns",
    )
    p.add_argument(
        "--pattern",
        default="auto",
        metavar="P",
        help="boustrophedon, snake (= skip:2), skip:K (every turn jumps ≥ K rows) or auto "
        "(default: boustrophedon if its turns fit the vehicle, else the smallest skip that does)",
    )
    p.add_argument("--part", type=int, metavar="N", help="which polygon of a multi-polygon file")


def register(sub: Any) -> None:
    p = sub.add_parser(
        "field",
        help="plan a field into rows and headland turns; account for coverage",
        description="Field work: `plan` turns a boundary into a route; `cover` accounts for what "
        "a trajectory log covered, skipped, overlapped and trod.",
    )
    fsub = p.add_subparsers(dest="field_command", metavar="SUBCOMMAND")
    plan = fsub.add_parser(
        "plan",
        help="plan headland passes, rows and turns; write the route",
        description="Plan a field: headland rings inside the boundary, rows W apart inside "
        "them, turns as waypoints that the corner planner can drive. The route's local frame has "
        "its origin at the boundary's first vertex. Exit 2 with one line naming the problem for a "
        "bad file, a field too small, or a route beyond the robot's limits.",
    )
    _add_plan_options(plan)
    plan.add_argument("--start", metavar="LAT,LON", help="start near here (default: origin)")
    plan.add_argument(
        "--out",
        type=Path,
        metavar="FILE",
        help="write the route: .csv (lat,lon, what `altar mcc route send` reads) or .geojson",
    )
    plan.add_argument("--plot", type=directory, metavar="DIR", help="write plan.png there")
    plan.add_argument("--json", action="store_true", help="print the plan's figures as JSON")
    plan.add_argument(
        "--max-distance",
        type=positive_float,
        metavar="M",
        help="the robot's max_waypoint_distance_m (default: robot.toml's default)",
    )
    plan.set_defaults(func=run_plan)

    cover = fsub.add_parser(
        "cover",
        help="coverage figures of a trajectory log (simulated or a robot's) against the plan",
        description="Plan the field as `plan` would, then account for a trajectory log "
        "(t,x,y,heading,... in the plan's local frame, as `altar sim --log` and `altar robot "
        "--log` write it): coverage, skipped, overlap, body outside, crop trodden.",
    )
    _add_plan_options(cover)
    cover.add_argument("log", type=Path, help="trajectory log CSV")
    cover.add_argument("--plot", type=directory, metavar="DIR", help="write coverage.png there")
    cover.set_defaults(func=run_cover)
    p.set_defaults(func=lambda args: _no_sub(p))


def _no_sub(p: argparse.ArgumentParser) -> int:
    p.print_help()
    return 2


def _fail(message: str) -> int:
    print(f"altar field: {message}", file=sys.stderr)
    return 2


def _request(args: argparse.Namespace, start: tuple[float, float] | None) -> PlanRequest:
    angle = None
    if str(args.angle).lower() != "auto":
        try:
            angle = float(args.angle)
        except ValueError:
            raise PlanError(f"--angle {args.angle!r} is not a number of degrees or auto") from None
    if args.headland_passes is not None and args.headland_passes < 0:
        raise PlanError(f"--headland-passes {args.headland_passes} must be ≥ 0")
    from altar.runtime.planner_node import PlannerConfig

    max_d = getattr(args, "max_distance", None)
    return PlanRequest(
        width_m=args.width,
        headland_passes=args.headland_passes,
        angle_deg=angle,
        pattern=args.pattern,
        start_xy=start,
        max_waypoints=PlannerConfig().capacity,
        max_waypoint_distance_m=max_d
        if max_d is not None
        else PlannerConfig().max_waypoint_distance_m,
    )


def _plan(args: argparse.Namespace) -> tuple[Any, Any]:
    from altar.field.plan import plan_field
    from altar.fieldwork.files import load_local_field
    from altar.geo import GeoError
    from altar.vehicle.params import ROBUROC4

    local = load_local_field(args.field, args.part)
    start = None
    if getattr(args, "start", None):
        try:
            lat_s, lon_s = str(args.start).split(",")
            start = local.frame.to_local(float(lat_s), float(lon_s))
        except (ValueError, GeoError):
            raise PlanError(f"--start {args.start!r} is not LAT,LON in degrees") from None
    print(f"planning {args.field} ({local.area_m2 / 1e4:.2f} ha)…", file=sys.stderr)
    plan = plan_field(local.polygon, _request(args, start), ROBUROC4)
    return local, plan


def run_plan(args: argparse.Namespace) -> int:
    if args.out is not None and args.out.suffix.lower() not in (".csv", ".geojson", ".json"):
        return _fail(f"--out {args.out}: the route file must end in .csv or .geojson")
    try:
        local, plan = _plan(args)
    except (FieldError, PlanError) as e:
        return _fail(str(e))
    from altar.field.estimate import estimate_time
    from altar.vehicle.params import ROBUROC4

    est = estimate_time(plan.waypoints, plan.kinds, ROBUROC4)
    if args.out is not None:
        from altar.fieldwork.files import write_route_csv, write_route_geojson

        try:
            if args.out.suffix.lower() == ".csv":
                write_route_csv(args.out, plan, local.frame)
            else:
                write_route_geojson(args.out, plan, local.frame)
        except OSError as e:
            return _fail(f"--out {args.out}: {e.strerror or e}")
    if args.plot:
        from altar.fieldwork.plots import write_plan_plot

        write_plan_plot(plan, args.plot)
    figures: dict[str, Any] = {
        "rows": len(plan.rows),
        "waypoints": len(plan.waypoints),
        "distance_m": est.distance_m,
        "work_time_s": est.work_time_s,
        "turn_time_s": est.turn_time_s,
        "angle_deg": plan.angle_deg,
        "field_m2": plan.field_m2,
        "speed_mps": est.speed_mps,
        "pattern": plan.pattern,
        "headland_passes": plan.headland_passes,
        "tight_turns": plan.tight_turns,
        "origin": {"lat": local.origin[0], "lon": local.origin[1]},
    }
    if args.json:
        print(json.dumps(figures))
    else:
        print(
            f"{args.field}: {plan.field_m2 / 1e4:.3f} ha, {len(plan.rows)} rows at "
            f"{plan.angle_deg:.1f}° ({plan.pattern}), {plan.headland_passes} headland passes, "
            f"{len(plan.waypoints)} waypoints, {est.distance_m:.0f} m, "
            f"work {est.work_time_s / 60:.1f} min + turns {est.turn_time_s / 60:.1f} min "
            f"at up to {est.speed_mps:g} m/s"
        )
    return 0


def run_cover(args: argparse.Namespace) -> int:
    try:
        local, plan = _plan(args)
    except (FieldError, PlanError) as e:
        return _fail(str(e))
    from altar.field.coverage import coverage
    from altar.sim.metrics import score
    from altar.sim.trajectory import Trajectory
    from altar.vehicle.params import ROBUROC4

    try:
        tr = Trajectory.read_csv(args.log)
    except (OSError, ValueError) as e:
        return _fail(str(e))
    print(f"accounting {args.log} ({len(tr)} samples)…", file=sys.stderr)
    scoring = score(tr, plan.waypoints, float("inf"))
    cov = coverage(plan, tr.t, tr.x, tr.y, tr.heading, scoring.segment, ROBUROC4, tr.v)
    if args.plot:
        from altar.fieldwork.plots import write_coverage_plot

        write_coverage_plot(plan, cov, args.plot, (tr.x, tr.y))
    print(
        json.dumps(
            {"field": cov.figures, "origin": {"lat": local.origin[0], "lon": local.origin[1]}}
        )
    )
    return 0
