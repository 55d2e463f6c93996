"""WaypointPlanner node: mission origin, distance limit, geofence, merge, read-back, publication."""

from __future__ import annotations

from altar.geo import LocalFrame
from altar.runtime.planner_node import PlannerConfig, WaypointPlannerNode
from altar.runtime.topics import Topics

ORIGIN = (57.0147, 9.986)
F = LocalFrame.at(*ORIGIN)


def _node(**kw):
    topics = Topics()
    return WaypointPlannerNode(topics, PlannerConfig(**kw), lambda: 0.0), topics


def test_waypoints_beyond_the_distance_limit_are_refused_and_change_nothing():
    node, _ = _node(origin=ORIGIN, max_waypoint_distance_m=100.0)
    assert node.add_waypoint(*F.to_latlon(50, 0))[0] == 0
    code, reason = node.add_waypoint(*F.to_latlon(150, 0))
    assert code == 0x03 and "150 m" in reason
    assert len(node.get_waypoints()) == 1


def test_geofence_refuses_outside_points():
    fence = tuple(F.to_latlon(x, y) for x, y in [(-10, -10), (10, -10), (10, 10), (-10, 10)])
    node, _ = _node(origin=ORIGIN, geofence=fence)
    assert node.add_waypoint(*F.to_latlon(5, 5))[0] == 0
    code, reason = node.add_waypoint(*F.to_latlon(15, 5))
    assert code == 0x03 and "geofence" in reason


def test_origin_is_the_first_waypoint_without_a_configured_one_and_resets_on_clear():
    node, topics = _node()
    assert node.frame is None
    node.add_waypoint(57.0, 10.0)
    assert node.frame is not None and node.frame.origin_lat_deg == 57.0
    node.add_waypoint(57.0001, 10.0)
    assert topics.line_segment.latest is not None and topics.line_segment.latest.valid
    node.clear_waypoints()
    assert node.frame is None and not topics.line_segment.latest.valid
    node.add_waypoint(56.0, 10.0)
    assert node.frame.origin_lat_deg == 56.0


def test_merge_and_read_back():
    node, _ = _node(origin=ORIGIN)
    pts = [F.to_latlon(0, 0), F.to_latlon(0.05, 0), F.to_latlon(10, 0)]
    for p in pts:
        assert node.add_waypoint(*p)[0] == 0
    assert node.get_waypoints() == [pts[0], pts[2]]
