"""The plan keeps the body inside the boundary: headland corners (moved, moved as a run, or
nudged), transits, and a transit leaving a row never ends its work early."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from shapely.geometry import LineString, box

from altar.field.boundary import to_local
from altar.field.clearance import MIN_TURN_RAD
from altar.field.plan import FieldPlan, PlanRequest, plan_field
from altar.field.space import (
    TRANSIT,
    RouteBuilder,
    TransitSpace,
    cell_transit,
    work_lost_m,
)
from altar.field.turns import TRACKING_MARGIN_M, corner_sweeps, turn_needs
from altar.fieldwork.files import read_field
from altar.planning.segments import turn_angle
from altar.vehicle.params import ROBUROC4

DATA = Path(__file__).parent / "data"


def _short_corners(plan: FieldPlan) -> list[float]:
    """Per corner nearer the boundary than the body's reach round it plus r.1's margin (over the
    legs a turn takes and the body's half length), by how much (m)."""
    sweeps = corner_sweeps(ROBUROC4)
    edge = plan.field.boundary
    pts = plan.waypoints
    out = []
    for i in range(1, len(pts) - 1):
        t = turn_angle(pts[i - 1], pts[i], pts[i + 1])
        if abs(t) < MIN_TURN_RAD:
            continue
        hold = sweeps.tangent_at(t) + ROBUROC4.length_m / 2.0
        near = []
        for j in (i - 1, i + 1):
            f = min(1.0, hold / math.dist(pts[i], pts[j]))
            near.append(
                (pts[i][0] + f * (pts[j][0] - pts[i][0]), pts[i][1] + f * (pts[j][1] - pts[i][1]))
            )
        gap = LineString([near[0], pts[i], near[1]]).distance(edge)
        short = sweeps.reach_at(t) + TRACKING_MARGIN_M - gap
        if short > 0.01:
            out.append(short)
    return out


@pytest.mark.parametrize(
    ("width", "most", "total", "worst"),
    [(1.0, 20, 1.0, 0.12), (1.5, 8, 0.3, 0.1), (3.0, 5, 0.4, 0.15)],
)
def test_corners_of_the_estonian_parcel_keep_the_body_inside(
    width: float, most: int, total: float, worst: float
) -> None:
    # Corners short of the body's reach (how many, by how much in all, the worst), before the
    # runs and nudges (c2f97a3) -> now: 1.0 m 59, 3.96 m, 0.158 m -> 17, 0.75, 0.112; 1.5 m 7,
    # 0.50, 0.126 -> 6, 0.25, 0.080; 3.0 m 7, 0.75, 0.175 -> 4, 0.32, 0.134 (the rest at transit
    # corners, where a chord between path nodes passes a bump). Driven (seed-route-field), the
    # body outside went 0.093 -> 0.000 m² at 1.0 m and 0.0003 -> 0.000 at 3.0 m.
    local = to_local(read_field(DATA / "ee_field_130.wkt"), None)
    plan = plan_field(local.polygon, PlanRequest(width), ROBUROC4)
    short = _short_corners(plan)
    assert len(short) <= most
    assert sum(short) <= total
    assert max(short, default=0.0) <= worst


@pytest.mark.parametrize("width", [1.0, 3.0])
def test_transits_keep_the_body_and_its_tracking_error_inside(width: float) -> None:
    # Before, transits kept only the body's half width (0.406 m): one passed 0.425 m from a hole.
    local = to_local(read_field(DATA / "ee_field_130.wkt"), None)
    plan = plan_field(local.polygon, PlanRequest(width), ROBUROC4)
    least = turn_needs(ROBUROC4).body_half_width_m + TRACKING_MARGIN_M
    edge = plan.field.boundary
    pts = plan.waypoints
    for i, kind in enumerate(plan.kinds):
        if kind == TRANSIT:
            assert LineString([pts[i], pts[i + 1]]).distance(edge) >= least - 1e-3, i


def test_a_transit_from_a_row_steps_off_rather_than_end_its_work_early() -> None:
    # A row ends going +x beside the headland; the next cell's row starts behind it. Turning
    # straight back (~170°) would put the vehicle on the transit for half the row (the change-
    # segment distance), its implement lifted: the transit steps off square first.
    field = box(-10.0, -20.0, 60.0, 20.0)
    needs = turn_needs(ROBUROC4)
    space = TransitSpace(field, needs.body_reach_m, needs.body_half_width_m + TRACKING_MARGIN_M)
    b = RouteBuilder()
    b.start((0.0, 0.0))
    b.to((40.0, 0.0), "row")
    start, into = (10.0, -2.0), (1.0, 0.0)
    pts = cell_transit(space, b, start, into, needs)
    assert work_lost_m((0.0, 0.0), (40.0, 0.0), (10.0, -2.0), needs) > 10.0  # the plain path
    assert work_lost_m((0.0, 0.0), (40.0, 0.0), pts[0], needs) <= 0.05
    assert pts[-1] == start
    assert all(space.clear(a, c) for a, c in zip([b.here, *pts], pts, strict=False))
