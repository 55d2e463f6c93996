"""The fleet supervisor's core (altar.fleet): the split, separation, abort and reassignment,
driven by an ideal team (kinematic.py) so only the supervisor's logic is under test."""

from __future__ import annotations

import itertools
import math

import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from kinematic import run_team
from shapely.geometry import LineString, Point, box

from altar.field.plan import HEADLAND, TRANSIT, TURN, PlanRequest, plan_field
from altar.field.space import TransitSpace, misfits
from altar.fleet.supervisor import FleetParams, RobotState, Supervisor
from altar.fleet.work import split_work
from altar.vehicle.params import ROBUROC4


def _plan(w_m: float = 80.0, h_m: float = 24.0, width: float = 1.5):  # type: ignore[no-untyped-def]
    return plan_field(box(0.0, 0.0, w_m, h_m), PlanRequest(width, angle_deg=90.0), ROBUROC4)


def _team(plan, n: int, params: FleetParams | None = None):  # type: ignore[no-untyped-def]
    names = [f"r{i}" for i in range(n)]
    sup = Supervisor(plan, names, ROBUROC4, params)
    return sup, names, [sup.default_start(k) for k in range(n)]


def test_split_balances_rows_by_estimated_time_and_keeps_every_row() -> None:
    plan = _plan(80.0, 40.0, 3.0)  # boustrophedon: any cut between rows is clean
    for n in (1, 2, 3, 4):
        work = split_work(plan, n, ROBUROC4)
        rows = [t for b in work.blocks for t in b]
        assert len(rows) == len(plan.rows)
        assert sorted(t.id for t in rows) == list(range(len(rows)))
        times = [sum(t.est_s for t in b) for b in work.blocks]
        longest_row = max(t.est_s for t in rows)
        assert max(times) - min(times) <= longest_row + 1e-6
        assert len(work.arcs) == n
        # The arcs together are the passes (each runs on by half a width past its cut).
        one = sum(a.length_m for a in split_work(plan, 1, ROBUROC4).arcs)
        assert sum(a.length_m for a in work.arcs) == pytest.approx(one, rel=0.1)


def test_a_skip_pattern_is_never_cut_inside_its_blocks() -> None:
    plan = _plan(80.0, 40.0, 1.5)  # snake: blocks of 4 rows worked out and back
    assert plan.pattern == "snake"
    for n in (2, 3, 4):
        lanes = [sorted(t.lane_m for t in b) for b in split_work(plan, n, ROBUROC4).blocks if b]
        lanes.sort()
        for a, b in itertools.pairwise(lanes):
            assert a[-1] < b[0]  # robots' rows do not interleave


def test_two_robots_finish_the_strip_faster_and_never_closer_than_the_separation() -> None:
    plan = _plan()
    one = run_team(*_team(plan, 1))
    sup, names, starts = _team(plan, 2)
    two = run_team(sup, names, starts)
    assert one["finished"] and two["finished"]
    assert two["min_sep"] >= 2.5
    assert float(two["time_s"]) < 0.75 * float(one["time_s"])  # type: ignore[arg-type]


def test_abort_stops_every_robot() -> None:
    plan = _plan()
    sup, names, starts = _team(plan, 3)
    states = {n: RobotState(*s) for n, s in zip(names, starts, strict=True)}
    assert sup.step(0.0, states)
    sup.abort()
    cmds = sup.step(0.2, states)
    assert {c.robot for c in cmds} == set(names)
    assert all(c.abort and not c.append for c in cmds)


def test_a_robot_down_for_good_has_its_rows_reassigned() -> None:
    plan = _plan(100.0, 30.0, 3.0)
    sup, names, starts = _team(plan, 3)
    res = run_team(sup, names, starts, fail={"r1": 60.0}, limit_s=4000.0)
    assert sup.robots["r1"].down
    assert sup.reassigned_rows > 0
    assert res["min_sep"] >= 2.5


def _unfit_plan_corners(sup: Supervisor) -> list[tuple[str, int]]:
    """Corners of the granted routes, between rows and the plan's turns, that the corner planner
    cannot drive. The plan's own corners all fit; only transits and headland arcs (the fleet's
    own geometry, held in the claims with a disc round such corners) may have others."""
    bad = []
    for name, r in sup.robots.items():
        p = r.path
        for j in range(1, r.sent - 1):
            if {p.kinds[j - 1], p.kinds[j]} & {TRANSIT, HEADLAND}:
                continue
            if not sup._drivable(p.points, j):
                bad.append((name, j))
    return bad


def test_a_row_worked_towards_a_stopped_robot_is_left_by_a_transit() -> None:
    # r1 stops mid-row; the rest of its row is worked towards it by r0, ending at the cut round
    # it. The next row's turn in the plan starts from that row's far end: taken from the cut,
    # it reversed on the spot, next to the stopped robot, and ran back along the whole row (a
    # real robot drove the reversal as a loop 1.8 m off its path: 2.18 m from the stopped one).
    plan = _plan(60.0, 36.0, 4.0)
    sup, names, starts = _team(plan, 2)
    res = run_team(sup, names, starts, fail={"r1": 90.0}, limit_s=3000.0)
    assert res["finished"] and sup.reassigned_rows > 0
    assert _unfit_plan_corners(sup) == []
    assert res["min_sep"] >= 2.5
    # No turn runs back along a row: each is as long as the plan's own turns at most.
    longest = max(
        math.dist(plan.waypoints[i], plan.waypoints[i + 1])
        for i, k in enumerate(plan.kinds)
        if k == TURN
    )
    r0 = sup.robots["r0"].path
    assert all(
        math.dist(r0.points[j], r0.points[j + 1]) <= longest + 1e-6
        for j, k in enumerate(r0.kinds)
        if k == TURN
    )


def test_a_transit_goes_round_a_keep_out_not_round_the_field() -> None:
    # A stopped robot's keep-out is a round hole in the transit space: the path finder's nodes
    # on its outline must see each other, or no path goes round it.
    field = box(0.0, 0.0, 100.0, 40.0).difference(Point(50.0, 20.0).buffer(3.2, quad_segs=8))
    space = TransitSpace(field, 0.8, 0.406)
    pts = [(45.0, 20.0), *space.path((45.0, 20.0), (55.0, 20.0))]
    assert pts[-1] == (55.0, 20.0)
    assert all(space.clear(a, b) for a, b in itertools.pairwise(pts))
    assert LineString(pts).length < 14.0  # round the hole (≈ 12.7 m), not via the field's corners


def test_a_transit_round_a_stopped_robot_has_only_drivable_corners() -> None:
    # Each corner the corner planner cannot drive is claimed with a 4.5 m disc; round a robot
    # 3.6 m away such a disc reaches it, and the robot going round would wait for good.
    plan = plan_field(box(0.0, 0.0, 100.0, 40.0), PlanRequest(3.0, angle_deg=90.0), ROBUROC4)
    sup = Supervisor(plan, ["a", "b"], ROBUROC4)
    sup._obstacles = {"b": (50.0, 20.0)}
    space = sup._make_space()
    pts = [(44.0, 20.0), *space.path((44.0, 20.0), (56.0, 20.0))]
    assert pts[-1] == (56.0, 20.0) and len(pts) > 2
    assert LineString(pts).distance(Point(50.0, 20.0)) >= sup.params.clearance_m
    assert misfits(sup.needs, pts) == 0


def test_params_are_checked() -> None:
    with pytest.raises(ValueError, match="min_separation_m"):
        FleetParams(min_separation_m=0.0)
    with pytest.raises(ValueError, match="settle_s"):
        FleetParams(settle_s=math.nan)
    with pytest.raises(ValueError, match="trim_m"):
        FleetParams(trim_m=-1.0)
    with pytest.raises(ValueError, match="max_trims"):
        FleetParams(max_trims=-1)
    with pytest.raises(ValueError, match="names"):
        Supervisor(_plan(), ["a", "a"], ROBUROC4)


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    w=st.floats(40.0, 90.0),
    h=st.floats(20.0, 40.0),
    width=st.sampled_from([1.5, 3.0, 4.0]),
    n=st.integers(1, 4),
    fail_at=st.one_of(st.none(), st.floats(5.0, 200.0)),
    sep=st.sampled_from([2.5, 3.0]),
)
@example(w=60.0, h=36.0, width=4.0, n=2, fail_at=90.0, sep=2.5)
@example(w=90.0, h=24.0, width=1.5, n=3, fail_at=90.0, sep=2.5)
def test_separation_is_never_violated(
    w: float, h: float, width: float, n: int, fail_at: float | None, sep: float
) -> None:
    plan = _plan(w, h, width)
    sup, names, starts = _team(plan, n, FleetParams(min_separation_m=sep))
    if any(math.dist(a, b) < sep for i, a in enumerate(starts) for b in starts[i + 1 :]):
        return  # a start the scenario would have to give apart; the supervisor cannot help it
    fail = {names[-1]: fail_at} if fail_at is not None and n > 1 else None
    res = run_team(sup, names, starts, fail=fail, limit_s=1500.0)
    assert res["min_sep"] >= sep
    # What a real robot drives wide is held in the claims: the plan's rows and turns, as granted,
    # are all drivable (a reversal at a row's end was not, and was not claimed).
    assert _unfit_plan_corners(sup) == []
