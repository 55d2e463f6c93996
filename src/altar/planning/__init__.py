"""Route planning: the waypoint list, its cursor, line segments and change-segment distances."""

from altar.planning.route import Route, RouteParams, Segment
from altar.planning.segments import change_segment_distance, next_angle

__all__ = ["Route", "RouteParams", "Segment", "change_segment_distance", "next_angle"]
