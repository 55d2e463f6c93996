"""The fleet supervisor's core (altar.fleet): the split, separation, abort and reassignment,
driven by an ideal team (kinematic.py) so only the supervisor's logic is under test."""

from __future__ import annotations

import itertools
import math

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from kinematic import run_team
from shapely.geometry import box

from altar.field.plan import PlanRequest, plan_field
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


def test_params_are_checked() -> None:
    with pytest.raises(ValueError, match="min_separation_m"):
        FleetParams(min_separation_m=0.0)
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
