"""What a plan itself covers (a perfectly tracking vehicle), and the geometry that decides it:
the strips' union, rows along edges, pieces of a line that meet, the first pass on the boundary."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import LineString, Point, Polygon, box

from altar.field.boundary import to_local
from altar.field.coverage import _strip, planned_cover
from altar.field.plan import PlanRequest, first_pass_m, plan_field
from altar.field.rows import math_dir, rows_rotated
from altar.field.space import HEADLAND
from altar.field.turns import TRACKING_MARGIN_M, corner_sweeps, turn_needs
from altar.fieldwork.files import read_field
from altar.vehicle.params import ROBUROC4

DATA = Path(__file__).parent / "data"


def test_a_row_swept_in_chunks_keeps_every_chunk() -> None:
    # A row of the Estonian plan at 1.0 m, sampled as the plan's polyline is: GEOS 3.13/3.14's
    # floating overlay dropped 30 m of its 150 m strip from the union of its 20 m chunks
    # (libgeos/geos#1344); the coverage overlays snap to a grid.
    a, b = (2.80, -26.38), (149.41, 6.84)
    n = math.ceil(math.dist(a, b) / 0.05)
    xs = np.linspace(a[0], b[0], n + 1)
    ys = np.linspace(a[1], b[1], n + 1)
    strip = _strip(xs, ys, 0.5)
    assert strip is not None
    assert strip.area == pytest.approx(math.dist(a, b) * 1.0, rel=1e-4)


@st.composite
def _stepped_fields(draw: st.DrawFn) -> tuple[Polygon, float]:
    """A 120 m × 40 m field whose south edge steps up part way along the rows (east-west): the
    step's edge runs along the rows at any phase against them (a step of up to W covers every
    phase; a higher one only adds corners, whose patches grow with W)."""
    w = draw(st.sampled_from([1.0, 3.0, 6.0]))
    step = draw(st.floats(0.0, w))
    at = draw(st.floats(30.0, 90.0))
    return Polygon([(0, 0), (at, 0), (at, step), (120, step), (120, 40), (0, 40)]), w


@given(_stepped_fields())
@settings(max_examples=12, deadline=None, derandomize=True)
def test_rows_cover_the_ground_along_an_edge_parallel_to_them(
    case: tuple[Polygon, float],
) -> None:
    # A line that misses the worked area by less than W/2 along such an edge still has its
    # strip over unworked ground: it is a row (before, up to W along the whole edge was left:
    # 98.7 % at 3.0 m with a 4 m step).
    field, w = case
    plan = plan_field(field, PlanRequest(w, angle_deg=90), ROBUROC4)
    assert planned_cover(plan).area / field.area >= 0.995


@st.composite
def _concave_fields(draw: st.DrawFn) -> Polygon:
    """A rectangle with a notch cut from its south side (a pinch for the lines above it)."""
    width = draw(st.floats(60.0, 120.0))
    depth = draw(st.floats(15.0, 40.0))
    x0 = draw(st.floats(10.0, width - 25.0))
    notch_w = draw(st.floats(5.0, 15.0))
    notch_h = draw(st.floats(3.0, depth - 6.0))
    return box(0, 0, width, depth).difference(box(x0, -1.0, x0 + notch_w, notch_h))


@given(_concave_fields(), st.sampled_from([1.0, 1.5, 3.0]))
@settings(max_examples=15, deadline=None, derandomize=True)
def test_pieces_of_one_line_never_work_the_same_ground(field: Polygon, w: float) -> None:
    # Two pieces of a line run on past a pinch narrower than the strip overlapped, and the
    # transit back from the first piece's end ran along it (half of a 98 m row unworked).
    inner = field.buffer(-(first_pass_m(w, turn_needs(ROBUROC4)) + w))
    if inner.is_empty or not isinstance(inner, Polygon):
        return
    by_line, _ = rows_rotated(inner, math_dir(90.0), w)
    for rows in by_line:
        for r, nxt in itertools.pairwise(rows):
            assert r.ex1 < nxt.ex0


@pytest.mark.parametrize(
    ("name", "part", "width", "least"),
    [
        # 99.825 % before the corner runs and nudges kept the body inside (0.093 m² outside,
        # driven, at 1.0 m): their wedges cost 0.04 pp; now 99.79 %.
        ("ee_field_130.wkt", None, 1.0, 0.9975),
        ("ee_field_130.wkt", None, 3.0, 0.999),
        ("us_iowa_two_cells.geojson", 1, 12.0, 0.999),
    ],
)
def test_real_parcels_plan_their_own_coverage(
    name: str, part: int | None, width: float, least: float
) -> None:
    # Before: 99.28 % (of it 99.51 % truly: the union), 99.18 % and 99.07 %: the sliver along the
    # boundary, a row's second half under its transit back, a row's width along an edge.
    local = to_local(read_field(DATA / name), part)
    plan = plan_field(local.polygon, PlanRequest(width), ROBUROC4)
    assert planned_cover(plan).area / plan.field.area >= least


def test_first_pass_puts_the_implement_edge_on_the_boundary_and_corners_clear_it() -> None:
    # A 1.0 m implement on a 60 m × 40 m field: the first pass runs 0.5 m from the boundary on
    # the straights (the implement's edge on it; before, 0.594 m everywhere, the 90° corner's
    # sweep), and each corner is moved in until the body's reach round it stays inside.
    field = box(0, 0, 60, 40)
    plan = plan_field(field, PlanRequest(1.0, angle_deg=90), ROBUROC4)
    needs = turn_needs(ROBUROC4)
    sweeps = corner_sweeps(ROBUROC4)
    assert first_pass_m(1.0, needs) == pytest.approx(0.5)
    edge = field.boundary
    pts = plan.waypoints
    first = [
        i
        for i, k in enumerate(plan.kinds)
        if k == HEADLAND and LineString(pts[i : i + 2]).distance(edge) < 0.6
    ]
    assert first
    mids = [Point((pts[i][0] + pts[i + 1][0]) / 2, (pts[i][1] + pts[i + 1][1]) / 2) for i in first]
    assert min(m.distance(edge) for m in mids) == pytest.approx(0.5, abs=1e-6)
    need_90 = sweeps.reach_at(math.pi / 2) + TRACKING_MARGIN_M
    for i in range(1, len(pts) - 1):
        if plan.kinds[i - 1] == HEADLAND == plan.kinds[i]:
            h1 = math.atan2(pts[i][1] - pts[i - 1][1], pts[i][0] - pts[i - 1][0])
            h2 = math.atan2(pts[i + 1][1] - pts[i][1], pts[i + 1][0] - pts[i][0])
            turn = abs(math.atan2(math.sin(h2 - h1), math.cos(h2 - h1)))
            if turn > math.radians(80):
                assert Point(pts[i]).distance(edge) >= need_90 - 1e-6
    # The body on a straight keeps the tracking margin.
    assert 0.5 - needs.body_half_width_m >= TRACKING_MARGIN_M - 1e-9
    assert planned_cover(plan).area / field.area >= 0.998


@given(st.floats(0.3, 2.19), st.booleans(), st.booleans())
@settings(max_examples=30, deadline=None, derandomize=True)
def test_omega_turns_between_close_rows_have_drivable_corners(
    gap: float, fwd: bool, up: bool
) -> None:
    # Rows closer than min_leg (2.2 m) had a square turn with no corner the law could plan; it
    # looped there and, near the boundary, swung the body out.
    from altar.field.plan import omega_turn
    from altar.field.space import misfits

    needs = turn_needs(ROBUROC4)
    y1 = gap if up else -gap
    out = 1.0 if fwd else -1.0
    pts = omega_turn(50.0 * out, 0.0, y1, fwd, needs)
    route = [(0.0, 0.0), *pts, (0.0, y1)]
    assert misfits(needs, route) == 0
    # Out of the row away from the next one, then across both ends, then back into the row.
    assert (pts[1][1] - pts[0][1]) * y1 < 0 < (pts[2][1] - pts[1][1]) * y1
    assert all((p[0] - 50.0 * out) * out >= 0.0 for p in pts)
