"""The figures of a team run (`altar fleet sim --json`, docs/fleet.md): the field's coverage over
all robots, computed from the true trajectories as for one robot (docs/field.md), and the
fleet's own figures."""

from __future__ import annotations

import math
from typing import Any

from altar.field.coverage import Coverage, Run, team_coverage
from altar.field.plan import WORKING_KINDS
from altar.fleet.work import ROW_TASK
from altar.fleetwork.run import FleetResult
from altar.sim.metrics import score
from altar.vehicle.params import ROBUROC4, VehicleParams


def sent_path(result: FleetResult, name: str) -> tuple[list[tuple[float, float]], list[str]]:
    """The waypoints a robot was sent (its route) and each segment's kind."""
    r = result.supervisor.robots[name]
    n = max(r.sent, 1)
    return list(r.path.points[:n]), list(r.path.kinds[: n - 1])


def working_flags(result: FleetResult) -> dict[str, list[int]]:
    """Per robot and sample: 1 while its geometric segment (simulation.md's membership, over
    the route it was sent) is a row or a headland pass; also fills each log's working column."""
    out: dict[str, list[int]] = {}
    limit = result.scenario.base.duration_limit_s
    for rr in result.runs:
        pts, kinds = sent_path(result, rr.name)
        tr = rr.trajectory
        if len(pts) < 2:
            flags = [0] * len(tr)
        else:
            seg = score(tr, pts, limit).segment
            flags = [1 if k < len(kinds) and kinds[k] in WORKING_KINDS else 0 for k in seg]
        tr.working = flags
        out[rr.name] = flags
    return out


def fleet_report(
    result: FleetResult, vehicle: VehicleParams = ROBUROC4
) -> tuple[dict[str, Any], Coverage]:
    sc = result.scenario.base
    run = sc.field_run
    assert run is not None
    flags = working_flags(result)
    runs = []
    for rr in result.runs:
        tr = rr.trajectory
        pts, _ = sent_path(result, rr.name)
        runs.append(Run(tr.t, tr.x, tr.y, tr.heading, [bool(f) for f in flags[rr.name]], tr.v, pts))
    cov = team_coverage(run.plan, runs, vehicle)
    field: dict[str, Any] = dict(cov.figures)
    field["planned"] = {
        "rows": len(run.plan.rows),
        "waypoints": len(run.plan.waypoints),
        "distance_m": run.estimate.distance_m,
        "work_time_s": run.estimate.work_time_s,
        "turn_time_s": run.estimate.turn_time_s,
        "angle_deg": run.plan.angle_deg,
        "pattern": run.plan.pattern,
        "headland_passes": run.plan.headland_passes,
        "width_m": run.plan.width_m,
    }
    sup = result.supervisor
    holds, hold_s = sup.holds()
    per_robot = []
    for rr in result.runs:
        r = sup.robots[rr.name]
        rows = sum(
            1
            for t, _, i1 in r.spans
            if t.kind == ROW_TASK and r.path.cum[min(i1, len(r.path.cum) - 1)] <= r.s + 0.5
        )
        tr = rr.trajectory
        dist = sum(
            math.hypot(tr.x[i + 1] - tr.x[i], tr.y[i + 1] - tr.y[i]) for i in range(len(tr) - 1)
        )
        f = flags[rr.name]
        work = sum(
            tr.t[i + 1] - tr.t[i] for i in range(len(tr) - 1) if f[i] and abs(tr.v[i]) > 0.01
        )
        per_robot.append(
            {
                "name": rr.name,
                "rows": rows,
                "distance_m": dist,
                "work_time_s": work,
                "finished": r.done,
                "stopped": None if rr.stop_reason is None else rr.stop_reason.name.lower(),
            }
        )
    fleet = {
        "robots": len(result.runs),
        "time_s": result.time_s,
        "min_separation_m": None
        if math.isinf(result.min_separation_m)
        else result.min_separation_m,
        "contacts": result.contacts,
        "holds": holds,
        "hold_time_s": hold_s,
        "reassigned_rows": sup.reassigned_rows,
        "dropped_m": sup.dropped_m,
        "finished": result.time_s is not None,
        "per_robot": per_robot,
    }
    out = {"origin": {"lat": sc.origin[0], "lon": sc.origin[1]}, "field": field, "fleet": fleet}
    return out, cov


__all__ = ["fleet_report", "sent_path", "working_flags"]
