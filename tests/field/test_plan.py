"""The planner: headlands, rows, patterns, turns inside the boundary, limits, speed."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import LineString, Polygon, box

from altar.field.boundary import to_local
from altar.field.estimate import estimate_time
from altar.field.order import min_jump, row_order
from altar.field.plan import ROW, TURN, PlanError, PlanRequest, plan_field
from altar.field.turns import turn_needs
from altar.fieldwork.files import read_field
from altar.vehicle.params import ROBUROC4

FIELDS = Path(__file__).parent / "data"
#: A concave (L-shaped) parcel, as the issue asks for one besides the real ones.
L_SHAPE = Polygon([(0, 0), (60, 0), (60, 20), (25, 20), (25, 50), (0, 50)])


@given(st.integers(min_value=4, max_value=60), st.integers(min_value=2, max_value=5))
@settings(max_examples=60, deadline=None)
def test_skip_orders_visit_every_row_with_long_jumps(n: int, k: int) -> None:
    order = row_order(n, "skip", k)
    if n < 2 * k:
        assert order is None
        return
    assert order is not None
    assert sorted(order) == list(range(n))
    assert min_jump(order) >= k


def test_rectangle_rows_headlands_and_turns() -> None:
    field = box(0, 0, 80, 24)
    plan = plan_field(field, PlanRequest(1.5, angle_deg=90), ROBUROC4)
    needs = turn_needs(ROBUROC4)
    assert plan.headland_passes == 2
    assert len(plan.rows) == 12  # (24 - 2 · 3 m of headland) / 1.5 m
    ys = sorted({round(a[1], 6) for a, _ in plan.rows})
    assert all(b - a == pytest.approx(1.5) for a, b in itertools.pairwise(ys))
    # 1.5 m rows are closer than the 2.2 m the corner planner needs: a skip pattern is chosen.
    assert needs.min_leg_m > 1.5
    assert plan.pattern == "snake"
    w = plan.waypoints
    for i, kind in enumerate(plan.kinds):
        if kind == TURN:
            assert math.dist(w[i], w[i + 1]) >= needs.min_leg_m - 1e-9
    # The body's reach along every waypoint leg stays inside the boundary (turns and rows).
    reach = needs.body_half_width_m
    assert field.contains(LineString(w).buffer(reach))
    assert plan.kinds.count(ROW) == 12


def test_real_parcel_with_holes_and_concave_field() -> None:
    ee = to_local(read_field(FIELDS / "ee_field_130.wkt"))
    plan = plan_field(ee.polygon, PlanRequest(1.5), ROBUROC4)
    assert len(plan.rows) > 100
    line = LineString(plan.waypoints)
    holes = [Polygon(r) for r in ee.polygon.interiors]
    # Every leg stays inside the boundary and off the obstacles, with the body's half width.
    assert ee.polygon.buffer(1e-6).contains(
        line.buffer(turn_needs(ROBUROC4).body_half_width_m - 0.01)
    )
    assert all(not line.intersects(h) for h in holes)
    lp = plan_field(L_SHAPE, PlanRequest(1.5, angle_deg=0), ROBUROC4)
    # North-south rows in an L: the line x = const splits into two cells, not one row over air.
    assert all(L_SHAPE.contains(LineString([a, b])) for a, b in lp.rows)


def test_boustrophedon_refused_when_turns_do_not_fit() -> None:
    with pytest.raises(PlanError, match="--pattern snake"):
        plan_field(box(0, 0, 40, 20), PlanRequest(1.5, pattern="boustrophedon"), ROBUROC4)
    plan = plan_field(box(0, 0, 60, 40), PlanRequest(3.0, pattern="boustrophedon"), ROBUROC4)
    assert plan.pattern == "boustrophedon"


def test_too_small_and_limits() -> None:
    with pytest.raises(PlanError, match="too small"):
        plan_field(box(0, 0, 4, 4), PlanRequest(1.0), ROBUROC4)
    with pytest.raises(PlanError, match="max_waypoint_distance_m"):
        plan_field(box(0, 0, 80, 24), PlanRequest(1.5, max_waypoint_distance_m=50.0), ROBUROC4)
    with pytest.raises(PlanError, match="capacity"):
        plan_field(box(0, 0, 80, 24), PlanRequest(1.5, max_waypoints=10), ROBUROC4)


def test_auto_angle_runs_along_the_long_side() -> None:
    plan = plan_field(box(0, 0, 100, 30), PlanRequest(2.0), ROBUROC4)
    assert plan.angle_deg in (90.0, 270.0 % 180)  # east-west rows: fewest turns


def test_estimate_is_positive_and_splits_work_and_turns() -> None:
    plan = plan_field(box(0, 0, 80, 24), PlanRequest(1.5, angle_deg=90), ROBUROC4)
    est = estimate_time(plan.waypoints, plan.kinds, ROBUROC4)
    assert est.work_time_s > 10 * est.turn_time_s > 0
    assert est.distance_m == pytest.approx(plan.distance_m)
    # The straights at top speed bound the work time from below.
    assert est.work_time_s > est.distance_m * 0.9 / est.speed_mps


@st.composite
def _convex_fields(draw: st.DrawFn) -> Polygon:
    """Random convex fields: a rotated, sheared rectangle 30..120 m by 20..60 m."""
    from shapely import affinity

    w = draw(st.floats(30.0, 120.0))
    h = draw(st.floats(20.0, 60.0))
    shear = draw(st.floats(-20.0, 20.0))
    angle = draw(st.floats(0.0, 180.0))
    poly = affinity.skew(box(0, 0, w, h), xs=shear)
    return affinity.rotate(poly, angle, origin=(0, 0))


@given(_convex_fields(), st.sampled_from([1.5, 2.5, 3.0]), st.sampled_from([None, 0.0, 33.0]))
@settings(max_examples=20, deadline=None)
def test_random_fields_plan_inside_with_drivable_turns(
    field: Polygon, width: float, angle: float | None
) -> None:
    try:
        plan = plan_field(field, PlanRequest(width, angle_deg=angle), ROBUROC4)
    except PlanError as e:
        assert "too small" in str(e) or "outside" in str(e)
        return
    needs = turn_needs(ROBUROC4)
    w = plan.waypoints
    assert len(plan.kinds) == len(w) - 1
    assert all(math.dist(a, b) >= 0.15 for a, b in itertools.pairwise(w))
    # The body's half width along the whole route stays inside the boundary.
    assert field.buffer(1e-6).contains(LineString(w).buffer(needs.body_half_width_m - 1e-3))
    # Rows work the area inside the headlands: each centre line lies within W/2 of it (a line
    # that misses it by less still has its strip over it, along an edge nearly parallel to the
    # rows) and its strip reaches into it.
    for r in plan.rows:
        line = LineString(r)
        assert plan.inner.buffer(width / 2 + 1e-6).contains(line)
        assert line.buffer(width / 2, cap_style="flat").intersection(plan.inner).area > 0.0
    if plan.tight_turns == 0:
        for i, kind in enumerate(plan.kinds):
            if kind == TURN:
                assert math.dist(w[i], w[i + 1]) >= needs.min_leg_m - 1e-6


def test_start_point_picks_the_nearest_row_end() -> None:
    field = box(0, 0, 80, 24)
    a = plan_field(field, PlanRequest(1.5, angle_deg=90, start_xy=(0.0, 0.0)), ROBUROC4)
    b = plan_field(field, PlanRequest(1.5, angle_deg=90, start_xy=(80.0, 24.0)), ROBUROC4)
    assert math.dist(a.waypoints[0], (0, 0)) < 10 < math.dist(b.waypoints[0], (0, 0))
    assert math.dist(b.waypoints[0], (80, 24)) < 10


def test_corner_room_table_is_conservative_against_the_corner_planner() -> None:
    from altar.field.turns import PLAN_YAW_SCALE, corner_room_m
    from altar.planning.corner import plan_corner
    from altar.planning.segments import change_segment_distance

    needs = turn_needs(ROBUROC4)
    for deg in (20, 45, 75, 100, 135):
        turn = math.radians(deg)
        room = corner_room_m(needs, turn)
        a, b = (0.0, 0.0), (40.0, 0.0)
        c = (40.0 + 40.0 * math.cos(turn), 40.0 * math.sin(turn))
        change = change_segment_distance(math.pi - turn, 2 * room)
        # The corner planner drives it within that room (at the law's conservative yaw scale).
        assert plan_corner(a, b, c, change, PLAN_YAW_SCALE, 1.0, cap_m=room) is not None, deg


def test_rectangle_and_l_routes_have_only_drivable_corners() -> None:
    from altar.field.space import misfits

    needs = turn_needs(ROBUROC4)
    rect = plan_field(box(0, 0, 80, 24), PlanRequest(1.5, angle_deg=90.0), ROBUROC4)
    assert rect.tight_turns == 0
    assert misfits(needs, list(rect.waypoints)) == 0
    el = plan_field(L_SHAPE, PlanRequest(1.5, angle_deg=0.0), ROBUROC4)
    w = list(el.waypoints)
    reflex = (25.0, 20.0)
    for i in range(1, len(w) - 1):
        if misfits(needs, w[i - 1 : i + 2]):
            # Only the first pass's arc round the reflex corner (radius d0 = 0.75 m, tighter
            # than the corner planner drives) is left; rows, turns and transits all fit.
            assert el.kinds[i - 1] == el.kinds[i] == "headland"
            assert math.dist(w[i], reflex) < 1.0


def _interior_deg(a: tuple[float, float], b: tuple[float, float], c: tuple[float, float]) -> float:
    u = (a[0] - b[0], a[1] - b[1])
    v = (c[0] - b[0], c[1] - b[1])
    cos = (u[0] * v[0] + u[1] * v[1]) / (math.hypot(*u) * math.hypot(*v))
    return math.degrees(math.acos(max(-1.0, min(1.0, cos))))


def test_rows_meet_oblique_headland_edges_square():
    """A field whose ends slant 15° off the rows: the straight leg between two row ends would
    meet one row at about 15°, a corner the vehicle cuts (the row's last metres go unworked);
    the turn steps square to the rows there, so no row meets its turn sharper than 90°."""
    from shapely import affinity

    from altar.field.plan import stepped_turn

    field = affinity.skew(box(0, 0, 60, 40), xs=-75.0)  # short sides 15° off the x axis
    # Three passes: a headland deep enough for the step and the body beyond it.
    req = PlanRequest(1.5, headland_passes=3, angle_deg=90.0, pattern="skip:2")
    plan = plan_field(field, req, ROBUROC4)
    w = plan.waypoints
    junctions = [
        _interior_deg(w[i], w[i + 1], w[i + 2])
        for i in range(len(plan.kinds) - 1)
        if plan.kinds[i] == ROW and plan.kinds[i + 1] == TURN
    ]
    assert junctions and min(junctions) >= 90.0 - 1e-6
    # The rows are worked to their ends: by simulation.md's membership (the vehicle leaves a
    # segment its change distance before the corner) no row loses more than a 90° corner's.
    import numpy as np

    from altar.field.coverage import plan_segments_per_point
    from altar.planning.route import RouteParams

    _, _, seg = plan_segments_per_point(w, 0.05)
    x90 = RouteParams().turn_radius_m / math.tan(math.pi / 4)
    for i, kind in enumerate(plan.kinds):
        if kind == ROW and i + 1 < len(plan.kinds) and plan.kinds[i + 1] == TURN:
            worked = float(np.sum(seg == i)) * 0.05
            assert worked >= math.dist(w[i], w[i + 1]) - x90 - 0.1
    # The step goes on the side whose row reaches further out, and keeps its legs ≥ the step.
    assert stepped_turn((10.0, 4.0), 0.0, 3.0, True, 2.2) == [(10.0, 0.0), (10.0, 2.2), (4.0, 3.0)]
    expected = [(4.0, 0.0), (10.0, 0.8), (10.0, 3.0)]
    assert stepped_turn((4.0, 10.0), 0.0, 3.0, True, 2.2) == [pytest.approx(p) for p in expected]
    assert stepped_turn((10.0, 9.5), 0.0, 3.0, True, 2.2) == [(10.0, 0.0), (9.5, 3.0)]
