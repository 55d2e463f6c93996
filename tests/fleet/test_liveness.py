"""Liveness after a failure (issue 17): on the 80 m × 24 m strip, with the ideal team
(kinematic.py), a robot stopped for good at any time leaves a field the others finish — every row
but what lies round the stopped robot is worked, min separation ≥ 2.5 m, no contact."""

from __future__ import annotations

import math
from typing import Any

import shapely
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from kinematic import run_team
from shapely.geometry import LineString, Point, box

from altar.field.plan import ROW, PlanRequest, plan_field
from altar.field.turns import turn_needs
from altar.fleet.supervisor import CUT_EXTRA_M, Supervisor
from altar.vehicle.params import ROBUROC4

PLAN = plan_field(box(0.0, 0.0, 80.0, 24.0), PlanRequest(3.0, angle_deg=90.0), ROBUROC4)
LIMIT_S = 1500.0  # the team finishes the strip in 180–350 s


def _rows_left_m(sup: Supervisor, res: dict[str, Any], spot: XY | None, radius_m: float) -> float:
    """The longest part of a plan row that no robot drove along a row segment, leaving out what
    lies within radius_m of the stopped robot's spot (from the routes the ideal robots followed:
    the sent waypoints, each segment's kind from the supervisor's path)."""
    driven = []
    for name, r in sup.robots.items():
        ideal = res["robots"][name]
        route, kinds = ideal.route, r.path.kinds
        for i in range(1, min(ideal.cursor, len(route))):
            if kinds[i - 1] == ROW:
                driven.append(LineString([route[i - 1], route[i]]))
        c = ideal.cursor
        if 0 < c < len(route) and kinds[c - 1] == ROW and math.dist(route[c - 1], ideal.pos) > 0:
            driven.append(LineString([route[c - 1], ideal.pos]))
    done = shapely.union_all(driven).buffer(0.05) if driven else None
    worst = 0.0
    for a, b in PLAN.rows:
        row = LineString([a, b])
        if spot is not None:
            row = row.difference(Point(spot).buffer(radius_m))
        if done is not None:
            row = row.difference(done)
        worst = max(worst, row.length)
    return worst


XY = tuple[float, float]


def _run(
    n: int, fail: dict[str, float] | None, coast_s: float = 0.0
) -> tuple[Supervisor, dict[str, Any]]:
    names = [f"r{k + 1}" for k in range(n)]
    sup = Supervisor(PLAN, names, ROBUROC4)
    starts = [sup.default_start(k) for k in range(n)]
    return sup, run_team(sup, names, starts, fail=fail, limit_s=LIMIT_S, coast_s=coast_s)


@st.composite
def _failures(draw: st.DrawFn) -> tuple[int, int, float, float]:
    n = draw(st.integers(2, 4))
    # Reported down at once, or while it still rolls on 1.2 m (a failsafe's braking, as the
    # bench's Iowa run: work cut round where it was reported came within the clearance of where
    # it stood).
    return (
        n,
        draw(st.integers(0, n - 1)),
        draw(st.floats(1.0, 300.0)),
        draw(st.sampled_from([0.0, 0.6])),
    )


@settings(
    max_examples=50,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow],
)
@given(case=_failures())
# The stalls of docs/fleet.md (r2 of three at 30, 60, 75 s; a 2.6 m piece of headland in a pocket
# at 30 s) and those found on the way (120 s: a piece's lane held for the whole row; 21.8 s: the
# convoy's approach through the stopped robot).
@example(case=(3, 1, 30.0, 0.0))
@example(case=(3, 1, 60.0, 0.0))
@example(case=(3, 1, 75.0, 0.0))
@example(case=(3, 1, 120.0, 0.0))
@example(case=(3, 1, 21.8, 0.0))
@example(case=(4, 3, 146.0, 0.0))
def test_the_others_finish_the_strip_whenever_one_robot_stops(
    case: tuple[int, int, float, float],
) -> None:
    n, who, at_s, coast_s = case
    name = f"r{who + 1}"
    sup, res = _run(n, {name: at_s}, coast_s)
    assert res["finished"], {k: sorted(r.blocked_by) for k, r in sup.robots.items()}
    assert res["min_sep"] >= sup.params.min_separation_m
    # No contact: bodies whose centres are farther apart than twice the body's reach cannot touch.
    assert res["min_sep"] > 2.0 * turn_needs(ROBUROC4).body_reach_m
    # Every row is worked but round the stopped robot: within the clearance and the cut beyond it
    # (CUT_EXTRA_M), plus the pieces under 1 m the cut drops.
    spot = res["robots"][name].pos
    radius = sup.params.clearance_m + CUT_EXTRA_M + 1.0
    assert _rows_left_m(sup, res, spot, radius) < 0.1


def test_a_cycle_of_waits_is_broken_without_dropping_work() -> None:
    # Four robots on six rows: r1 finishing its row beside the headland where r3 waits to enter
    # the next row, r2 behind them; each held by the next, all waited for good (the run ended at
    # its limit). The last name of the cycle now leaves the others' way and comes back.
    sup, res = _run(4, None)
    assert res["finished"]
    assert sup.dropped_m == 0.0
    assert res["min_sep"] >= sup.params.min_separation_m
    assert _rows_left_m(sup, res, None, 0.0) < 0.1
