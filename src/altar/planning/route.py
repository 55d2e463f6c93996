"""The route: every waypoint kept, plus a cursor on the segment being driven.

Worksheet 6.2's planner deleted each used waypoint; the MCC must be able to read the route back,
so this one keeps the list and moves a cursor instead. The 6.2 publication cases, in cursor terms:
  1. `advance()` (the controller's reqLineSegment) publishes the next segment;
  2. `add()` publishes the active segment when its end waypoint arrives;
  3. `add()` publishes it again when the waypoint after it arrives (its next angle is now known);
  4. `clear()` publishes an invalid segment (None).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from altar.planning.segments import (
    EFFECTIVE_RADIUS_M,
    MIN_CHANGE_DISTANCE_M,
    Point,
    change_segment_distance,
    next_angle,
)

#: The next angle of the last segment, as 6.2 marks it.
LAST_SEGMENT = -1.0


@dataclass(frozen=True, slots=True)
class RouteParams:
    """Tunables of the planner (metres)."""

    merge_distance_m: float = 0.1
    turn_radius_m: float = EFFECTIVE_RADIUS_M
    min_change_distance_m: float = MIN_CHANGE_DISTANCE_M
    capacity: int = 65535

    def __post_init__(self) -> None:
        if not self.merge_distance_m >= 0.0:
            raise ValueError(f"merge_distance_m must be ≥ 0, got {self.merge_distance_m!r}")
        if not self.turn_radius_m > 0.0:
            raise ValueError(f"turn_radius_m must be > 0, got {self.turn_radius_m!r}")
        if self.capacity < 2:
            raise ValueError(f"capacity must be ≥ 2, got {self.capacity!r}")


@dataclass(frozen=True, slots=True)
class Segment:
    """A line segment of the route in the local frame (m), with the turn that follows it."""

    index: int
    start: Point
    end: Point
    #: Angle to the next segment (rad, π = straight on), or −1 for the last segment.
    next_angle_rad: float
    #: Along-track distance before the end at which to change segment (m); 0 for the last one.
    change_distance_m: float

    @property
    def is_last(self) -> bool:
        return self.next_angle_rad == LAST_SEGMENT

    @property
    def length_m(self) -> float:
        return math.hypot(self.end[0] - self.start[0], self.end[1] - self.start[1])

    @property
    def direction_rad(self) -> float:
        return math.atan2(self.end[1] - self.start[1], self.end[0] - self.start[0])

    def along_track_remaining_m(self, x_m: float, y_m: float) -> float:
        """Distance left to the end, measured along the segment from the point's projection."""
        dx, dy = self.end[0] - self.start[0], self.end[1] - self.start[1]
        length = math.hypot(dx, dy)
        return length - ((x_m - self.start[0]) * dx + (y_m - self.start[1]) * dy) / length

    def cross_track_m(self, x_m: float, y_m: float) -> float:
        """Signed distance from the line, left of the direction of travel positive (m)."""
        dx, dy = self.end[0] - self.start[0], self.end[1] - self.start[1]
        return (dx * (y_m - self.start[1]) - dy * (x_m - self.start[0])) / math.hypot(dx, dy)


class RouteFull(Exception):
    """The waypoint list holds its capacity."""


class Route:
    """Waypoints in the local frame (m) and the cursor: the index of the active segment's start."""

    def __init__(self, params: RouteParams | None = None) -> None:
        self.params = params if params is not None else RouteParams()
        self._waypoints: list[Point] = []
        self._cursor = 0

    @property
    def waypoints(self) -> tuple[Point, ...]:
        return tuple(self._waypoints)

    def __len__(self) -> int:
        return len(self._waypoints)

    @property
    def cursor(self) -> int:
        return self._cursor

    def add(self, x_m: float, y_m: float) -> Segment | None:
        """Append a waypoint; return the active segment if this publishes it (cases 2 and 3).

        A waypoint closer than the merge distance to the previous one is accepted and merged
        (the list does not grow). Raises RouteFull when the list is at capacity.
        """
        if not (math.isfinite(x_m) and math.isfinite(y_m)):
            raise ValueError(f"waypoint ({x_m!r}, {y_m!r}) is not finite")
        if self._waypoints:
            px, py = self._waypoints[-1]
            if math.hypot(x_m - px, y_m - py) < self.params.merge_distance_m:
                return None
        if len(self._waypoints) >= self.params.capacity:
            raise RouteFull(f"the route holds its capacity of {self.params.capacity} waypoints")
        self._waypoints.append((x_m, y_m))
        n = len(self._waypoints)
        if n in (self._cursor + 2, self._cursor + 3):
            return self.active_segment()
        return None

    def clear(self) -> None:
        """Empty the list and reset the cursor (case 4: the active segment becomes invalid)."""
        self._waypoints.clear()
        self._cursor = 0

    def segment(self, index: int) -> Segment | None:
        """Segment `index` (from waypoint index to index + 1), or None if it does not exist."""
        wps = self._waypoints
        if index < 0 or index + 1 >= len(wps):
            return None
        a, b = wps[index], wps[index + 1]
        length = math.hypot(b[0] - a[0], b[1] - a[1])
        if index + 2 < len(wps):
            c = wps[index + 2]
            theta = next_angle(a, b, c)
            x = change_segment_distance(
                theta, length, self.params.turn_radius_m, self.params.min_change_distance_m
            )
            # Beyond 5.4: in a hairpin (θ_next < 90°) the change point lies along the next
            # segment too, at x·cos(θ_next) from its start. Keep it within that segment's first
            # half, or a short next leg would start "already finished".
            next_length = math.hypot(c[0] - b[0], c[1] - b[1])
            along_next = math.cos(theta)
            if along_next > 1e-9:
                x = max(min(x, next_length / 2.0 / along_next), self.params.min_change_distance_m)
            return Segment(index, a, b, theta, x)
        return Segment(index, a, b, LAST_SEGMENT, 0.0)

    def active_segment(self) -> Segment | None:
        return self.segment(self._cursor)

    def next_segment(self) -> Segment | None:
        return self.segment(self._cursor + 1)

    def advance(self) -> Segment | None:
        """Move the cursor to the next segment (case 1) and return it (None past the end).

        Past the last segment the cursor rests on the last waypoint, so waypoints added later
        extend the route from the last reached waypoint.
        """
        if self._cursor + 1 < len(self._waypoints):
            self._cursor += 1
        return self.active_segment()

    def select(self, cursor: int) -> Segment | None:
        """Put the cursor on segment `cursor` (clamped to the list) and return it."""
        self._cursor = max(0, min(cursor, max(len(self._waypoints) - 1, 0)))
        return self.active_segment()
