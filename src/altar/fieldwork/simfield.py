"""Field scenarios in the simulator: segment kinds in the metrics, the `working` column and the
coverage figures (simulation.md, "Keys other open issues add"; docs/field.md)."""

from __future__ import annotations

import math
from typing import Any

from altar.field.coverage import Coverage, coverage
from altar.field.plan import WORKING_KINDS, FieldPlan
from altar.sim.metrics import Scoring
from altar.sim.trajectory import Trajectory
from altar.vehicle.params import ROBUROC4, VehicleParams

#: simulation.md's settled samples: scored samples this far past acquisition along the segment.
SETTLED_AFTER_M = 2.0


def working_flags(plan: FieldPlan, scoring: Scoring) -> list[int]:
    """1 where the sample's geometric segment is a row or a headland pass."""
    return [1 if plan.is_working(k) else 0 for k in scoring.segment]


def tag_tracking(plan: FieldPlan, tr: Trajectory, scoring: Scoring) -> None:
    """Tracking metrics over working (row and headland) segments only; turns apart.

    `max_xte_m`, `rms_xte_m` and the settled figures are recomputed from the per-sample scoring
    over working segments; `turn_max_xte_m` is the largest scored error on turns and transits.
    Each segment entry gains its `kind`.
    """
    m = scoring.metrics
    n_seg = len(plan.kinds)
    max_w = 0.0
    sq = 0.0
    n = 0
    turn_max: float | None = None
    acq_s: dict[int, float] = {}
    settled_max: float | None = None
    settled_sq = 0.0
    settled_n = 0
    wps = plan.waypoints
    for i, (k, e, scored) in enumerate(
        zip(scoring.segment, scoring.xte, scoring.scored, strict=True)
    ):
        if not scored or k >= n_seg:
            continue
        ae = abs(e)
        if plan.kinds[k] in WORKING_KINDS:
            max_w = max(max_w, ae)
            sq += e * e
            n += 1
            (ax, ay), (bx, by) = wps[k], wps[k + 1]
            length = math.hypot(bx - ax, by - ay)
            s = ((tr.x[i] - ax) * (bx - ax) + (tr.y[i] - ay) * (by - ay)) / length
            s0 = acq_s.setdefault(k, s)
            if s >= s0 + SETTLED_AFTER_M:
                settled_max = ae if settled_max is None else max(settled_max, ae)
                settled_sq += e * e
                settled_n += 1
        else:
            turn_max = ae if turn_max is None else max(turn_max, ae)
    for entry in m.get("segments", []):
        k = entry["segment"]
        entry["kind"] = plan.kinds[k] if k < n_seg else "row"
        if (
            not entry["acquired"]
            and entry["max_xte_m"] is not None
            and entry["kind"] in WORKING_KINDS
        ):
            max_w = max(max_w, entry["max_xte_m"])
    m["max_xte_m"] = max_w if n else m.get("max_xte_m")
    m["rms_xte_m"] = math.sqrt(sq / n) if n else None
    m["turn_max_xte_m"] = turn_max
    m["settled_max_xte_m"] = settled_max
    m["settled_rms_xte_m"] = math.sqrt(settled_sq / settled_n) if settled_n else None


def field_coverage(
    plan: FieldPlan, tr: Trajectory, scoring: Scoring, vehicle: VehicleParams = ROBUROC4
) -> Coverage:
    return coverage(plan, tr.t, tr.x, tr.y, tr.heading, scoring.segment, vehicle, tr.v)


def field_report(
    run: Any, tr: Trajectory, scoring: Scoring, vehicle: VehicleParams = ROBUROC4
) -> tuple[dict[str, Any], Coverage]:
    """Tag the metrics, fill the log's working column and return the "field" object."""
    plan: FieldPlan = run.plan
    tag_tracking(plan, tr, scoring)
    tr.working = working_flags(plan, scoring)
    cov = field_coverage(plan, tr, scoring, vehicle)
    out: dict[str, Any] = dict(cov.figures)
    out["planned"] = {
        "rows": len(plan.rows),
        "waypoints": len(plan.waypoints),
        "distance_m": run.estimate.distance_m,
        "work_time_s": run.estimate.work_time_s,
        "turn_time_s": run.estimate.turn_time_s,
        "angle_deg": plan.angle_deg,
        "pattern": plan.pattern,
        "headland_passes": plan.headland_passes,
        "width_m": plan.width_m,
    }
    return out, cov
