"""Sharp tips of headland rings are cut to corners the default law can drive (issue 13: the body
went 11.7 m² outside the Estonian parcel where the law looped round three undrivable ring tips),
and transits round a hole go round it, not round the field."""

from __future__ import annotations

import itertools
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import LineString, MultiPoint, Point, Polygon

from altar.field.boundary import to_local
from altar.field.coverage import _body_outside
from altar.field.headland import TIP_CUT_REACH_LEGS, cut_tips
from altar.field.plan import FieldPlan, PlanRequest, plan_field
from altar.field.space import HEADLAND, XY, TransitSpace, misfits
from altar.field.turns import turn_needs
from altar.fieldwork.files import read_field
from altar.sim.run import simulate
from altar.sim.scenario import parse_scenario
from altar.vehicle.params import ROBUROC4

DATA = Path(__file__).parent / "data"
NEEDS = turn_needs(ROBUROC4)


def _bad_corners(pts: list[XY]) -> list[int]:
    n = len(pts)
    return [i for i in range(n) if misfits(NEEDS, [pts[i - 1], pts[i], pts[(i + 1) % n]])]


def _ring(coords: list[XY]) -> LineString:
    return LineString([*coords, coords[0]])


def test_a_sharp_tip_is_cut_inside_by_the_least_area() -> None:
    # A 40 m square run clockwise whose corner at (40, 0) is cut by a 0.6 m edge: two 45° corners
    # with 0.6 m between them, which the corner planner cannot drive.
    ring = _ring([(0.0, 0.0), (0.0, 40.0), (40.0, 40.0), (40.0, 0.42), (39.58, 0.0)])
    keep = Polygon(ring.coords).buffer(0.1, join_style="mitre")
    assert _bad_corners(list(ring.coords)[:-1])
    cut = cut_tips(ring, keep, NEEDS)
    pts = [(float(x), float(y)) for x, y in cut.coords[:-1]]
    assert _bad_corners(pts) == []
    assert keep.contains(cut)
    # Every new point lies on the old ring, and the cut takes off little of the ring's area.
    assert all(ring.distance(Point(p)) < 1e-9 for p in pts)
    lost = Polygon(ring.coords).area - Polygon(cut.coords).area
    assert 0.0 < lost < 1.0
    # The untouched corners stay where they were.
    assert {(0.0, 0.0), (0.0, 40.0), (40.0, 40.0)} <= set(pts)


@given(st.floats(20.0, 160.0), st.floats(0.2, 1.5), st.floats(0.5, 3.0))
@settings(max_examples=30, deadline=None)
def test_cut_rings_stay_inside_and_on_the_ring(
    tip_deg: float, flat_m: float, depth_m: float
) -> None:
    # A field 30 m across with a tip of any angle, blunted by a short flat edge; its ring at
    # depth_m, made as the planner makes them.
    half = math.radians(tip_deg) / 2.0
    length = 15.0 / math.tan(half)
    x_flat = length - (flat_m / 2.0) / math.tan(half)
    field = Polygon([(0.0, -15.0), (0.0, 15.0), (x_flat, flat_m / 2.0), (x_flat, -flat_m / 2.0)])
    inner = field.buffer(-depth_m, quad_segs=2)
    if not isinstance(inner, Polygon) or inner.area < 1.0:
        return
    ring = LineString(inner.exterior.coords).simplify(0.05)
    keep = field.buffer(-depth_m + 0.1, quad_segs=2)
    before = _bad_corners(list(ring.coords)[:-1])
    cut = cut_tips(ring, keep, NEEDS)
    pts = [(float(x), float(y)) for x, y in cut.coords[:-1]]
    assert len(_bad_corners(pts)) <= len(before)
    if tip_deg <= 100.0:  # sharper tips leave a field too short for a drivable ring at all
        assert _bad_corners(pts) == []
    assert keep.buffer(1e-6).contains(cut)
    assert all(ring.distance(Point(p)) < 1e-6 for p in pts)
    # The ring changes only near the corners that were not drivable.
    changed = Polygon(ring.coords).symmetric_difference(Polygon(cut.coords))
    reach = max(TIP_CUT_REACH_LEGS) * NEEDS.min_leg_m + 1e-6
    ring_pts = list(ring.coords)[:-1]
    near = MultiPoint([ring_pts[i] for i in before]).buffer(reach)
    assert changed.difference(near).area < 1e-6


@pytest.fixture(scope="module")
def ee_plan() -> FieldPlan:
    local = to_local(read_field(DATA / "ee_field_130.wkt"))
    return plan_field(local.polygon, PlanRequest(1.5), ROBUROC4)


def test_every_headland_corner_of_the_estonian_parcel_is_drivable(ee_plan: FieldPlan) -> None:
    w, k = ee_plan.waypoints, ee_plan.kinds
    bad = [
        i
        for i in range(1, len(w) - 1)
        if k[i - 1] == HEADLAND == k[i] and misfits(NEEDS, [w[i - 1], w[i], w[i + 1]])
    ]
    assert bad == []


def _pieces_near(plan: FieldPlan, centre: XY) -> list[list[list[float]]]:
    """Every headland run passing within 5 m of `centre`: the route from 15 m before its nearest
    point to 12 m after it."""
    w, k = plan.waypoints, plan.kinds
    line = LineString(w)
    cum = np.concatenate([[0.0], np.cumsum([math.dist(a, b) for a, b in itertools.pairwise(w)])])
    out = []
    j = 0
    while j < len(k):
        if k[j] != HEADLAND:
            j += 1
            continue
        e = j
        while e < len(k) and k[e] == HEADLAND:
            e += 1
        run = LineString(w[j : e + 1])
        if run.distance(Point(centre)) < 5.0:
            s0 = cum[j] + run.project(Point(centre))
            inner = [w[i] for i in range(len(w)) if s0 - 15.0 < cum[i] < s0 + 12.0]
            ends = [line.interpolate(s0 - 15.0).coords[0], line.interpolate(s0 + 12.0).coords[0]]
            out.append([[float(x), float(y)] for x, y in [ends[0], *inner, ends[1]]])
        j = e
    return out


def test_driving_the_estonian_tips_keeps_the_body_inside(ee_plan: FieldPlan) -> None:
    # The two tips where the body went out (ring legs near (191, -44) and (61, -77)), each pass,
    # under seed-route-field's disturbances (the reproducer's scenario, the field's frame).
    base = tomllib.loads((DATA / "ee-ring-oscillation.toml").read_text())
    pieces = [p for c in ((190.5, -44.0), (61.1, -76.6)) for p in _pieces_near(ee_plan, c)]
    assert len(pieces) == 2 * ee_plan.headland_passes
    for pts in pieces:
        sc = parse_scenario({**base, "waypoints": pts, "duration_limit_s": 120}, "tip")
        tr = simulate(sc, "default", record_aims=False).trajectory
        xs, ys, hs = (np.asarray(v) for v in (tr.x, tr.y, tr.heading))
        assert math.dist((xs[-1], ys[-1]), pts[-1]) < 0.5  # the piece was driven to its end
        assert _body_outside(ee_plan.field, xs, ys, hs, ROBUROC4).area <= 0.01


def test_a_transit_round_a_hole_hugs_it() -> None:
    # Round a simplified hole ring, neighbouring path nodes must see each other; before, the
    # chords between them cut into the hole's clearance and transits went round by far corners
    # (on the Estonian parcel at 1.0 m, a 29 m detour arriving at a ring at 125°).
    hole = Point(50.0, 50.0).buffer(5.0, quad_segs=16)
    field = Polygon([(0, 0), (100, 0), (100, 100), (0, 100)], [list(hole.exterior.coords)])
    space = TransitSpace(field, NEEDS.body_reach_m, NEEDS.body_half_width_m)
    a, b = (50.0, 42.0), (50.0, 58.0)
    assert not space.clear(a, b)
    path = [a, *space.path(a, b)]
    assert all(space.clear(p, q) for p, q in itertools.pairwise(path))
    # Half round a circle of about 5.4 m radius from 8 m out: about 23 m.
    assert LineString(path).length < 26.0
