"""Route planning: cursor, the 6.2 publication cases, merging, figure 5.10."""

from __future__ import annotations

import itertools
import math

import pytest

from altar.planning import Route, RouteParams, change_segment_distance, next_angle
from altar.planning.route import RouteFull


def test_figure_5_10_change_distance():
    r = 1.02
    assert change_segment_distance(math.pi / 2, 100.0) == pytest.approx(r)
    assert change_segment_distance(math.radians(60), 100.0) == pytest.approx(
        r / math.tan(math.pi / 6)
    )
    assert change_segment_distance(math.radians(120), 100.0) == pytest.approx(r / math.sqrt(3))
    assert change_segment_distance(math.pi, 100.0) == 0.055  # floored at r.1
    assert change_segment_distance(0.0, 10.0) == 5.0  # capped at half the segment
    xs = [change_segment_distance(math.radians(a), 1e9) for a in range(10, 181, 10)]
    assert all(a > b for a, b in itertools.pairwise(xs))  # decreasing in θ_next


def test_next_angle():
    assert next_angle((0, 0), (1, 0), (2, 0)) == pytest.approx(math.pi)
    assert next_angle((0, 0), (1, 0), (1, 1)) == pytest.approx(math.pi / 2)
    assert next_angle((0, 0), (1, 0), (1, -1)) == pytest.approx(math.pi / 2)
    assert next_angle((0, 0), (1, 0), (0, 0.0001)) == pytest.approx(0.0, abs=1e-3)
    # The seed route's sharp turn at (20, 20) back to (5, 5): 45°.
    assert math.degrees(next_angle((20, 0), (20, 20), (5, 5))) == pytest.approx(45.0)


def test_publication_cases_in_cursor_terms():
    r = Route()
    assert r.add(0, 0) is None  # one waypoint: no segment
    s = r.add(10, 0)  # case 2: 1 → 2 publishes the segment, last (−1)
    assert s is not None and s.index == 0 and s.next_angle_rad == -1.0 and s.is_last
    s = r.add(10, 10)  # case 3: 2 → 3 republishes it with its next angle
    assert s is not None and s.index == 0 and s.next_angle_rad == pytest.approx(math.pi / 2)
    assert r.add(0, 10) is None  # further waypoints change nothing published
    s = r.advance()  # case 1: the controller asks for the next segment
    assert s is not None and s.index == 1 and s.start == (10, 0)
    assert r.waypoints == ((0, 0), (10, 0), (10, 10), (0, 10))  # nothing deleted
    r.clear()  # case 4: invalid segment
    assert r.active_segment() is None and r.cursor == 0 and len(r) == 0


def test_route_end_and_extension_from_the_last_reached_waypoint():
    r = Route()
    for p in [(0, 0), (10, 0)]:
        r.add(*p)
    assert r.advance() is None  # past the end: cursor on the last waypoint
    assert r.cursor == 1
    s = r.add(10, 10)
    assert s is not None and s.index == 1 and s.start == (10, 0)


def test_close_waypoints_are_merged():
    r = Route()
    r.add(0, 0)
    r.add(0.05, 0)
    r.add(5, 0)
    r.add(5.0, 0.099)
    assert r.waypoints == ((0, 0), (5, 0))


def test_segment_geometry_and_capacity():
    r = Route(RouteParams(capacity=3))
    for p in [(0, 0), (10, 0), (10, 10)]:
        r.add(*p)
    with pytest.raises(RouteFull):
        r.add(0, 10)
    s = r.active_segment()
    assert s.length_m == 10 and s.direction_rad == 0.0
    assert s.along_track_remaining_m(3, 1) == pytest.approx(7)
    assert s.cross_track_m(3, 1) == pytest.approx(1) and s.cross_track_m(3, -2) == pytest.approx(-2)
    with pytest.raises(ValueError, match="not finite"):
        r.add(math.nan, 0)


def test_hairpin_change_point_stays_within_the_next_segments_first_half():
    # A 170° turn onto a 4.8 m leg: 5.4's x (capped at half of this 10.5 m segment) would put
    # the change point beyond the whole next segment.
    r = Route()
    for p in [
        (0.0, 0.0),
        (10.5, 0.0),
        (10.5 - 4.8 * math.cos(math.radians(10)), 4.8 * math.sin(math.radians(10))),
    ]:
        r.add(*p)
    s = r.active_segment()
    assert s.next_angle_rad == pytest.approx(math.radians(10))
    assert s.change_distance_m == pytest.approx(4.8 / 2 / math.cos(math.radians(10)))
    nxt = r.next_segment()
    change_point = (10.5 - s.change_distance_m, 0.0)
    assert nxt.along_track_remaining_m(*change_point) == pytest.approx(2.4)
