"""WaypointPlanner node (6.2): the route, its cursor, and the line segments it publishes.

Services (table 6.3): clearWaypoints, getWaypoints, reqLineSegment — here methods; plus
addWaypoint, which answers the protocol's checks (distance from the mission origin, geofence,
capacity). The mission origin is the configured one, else the first waypoint after start or clear.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from altar.geo import GeoError, LocalFrame
from altar.planning.route import Route, RouteFull, RouteParams, Segment
from altar.planning.segments import inside_polygon
from altar.runtime.topics import INVALID_SEGMENT, LineSegment, Topics, Waypoint

ADD_OK = 0x00
ADD_OUT_OF_RANGE = 0x03
ADD_LIST_FULL = 0x06


@dataclass(frozen=True, slots=True)
class PlannerConfig:
    origin: tuple[float, float] | None = None  # lat, lon degrees
    max_waypoint_distance_m: float = 2000.0
    #: Optional geofence polygon, (lat, lon) vertices.
    geofence: tuple[tuple[float, float], ...] = ()
    #: Keep-out areas inside the geofence (a field's holes), (lat, lon) rings.
    geofence_holes: tuple[tuple[tuple[float, float], ...], ...] = ()
    capacity: int = 65535

    def __post_init__(self) -> None:
        if not self.max_waypoint_distance_m > 0:
            raise ValueError(
                f"max_waypoint_distance_m must be > 0, got {self.max_waypoint_distance_m!r}"
            )
        if self.geofence and len(self.geofence) < 3:
            raise ValueError(f"a geofence needs at least 3 vertices, got {len(self.geofence)}")
        if self.geofence_holes and not self.geofence:
            raise ValueError("geofence keep-out areas need a geofence")
        for i, hole in enumerate(self.geofence_holes, 1):
            if len(hole) < 3:
                raise ValueError(f"geofence keep-out area {i} needs at least 3 vertices")


class WaypointPlannerNode:
    def __init__(self, topics: Topics, config: PlannerConfig, clock: Callable[[], float]) -> None:
        self.topics = topics
        self.config = config
        self._clock = clock
        self.route = Route(RouteParams(capacity=config.capacity))
        self._geo: list[tuple[float, float]] = []
        self.frame: LocalFrame | None = (
            LocalFrame.at(*config.origin) if config.origin is not None else None
        )
        self._fence_local: list[tuple[float, float]] = []
        self._holes_local: list[list[tuple[float, float]]] = []
        if self.frame is not None and config.geofence:
            self._localise_fence(self.frame)
        #: Called after a clear (the controller stops a vehicle in auto).
        self.on_cleared: Callable[[], None] | None = None
        #: Called after the route changed (an add, a clear), before the request is answered:
        #: the runtime writes its kept state there, so an acknowledged waypoint survives a crash.
        self.on_changed: Callable[[], None] | None = None

    # --- services -------------------------------------------------------------------------
    def add_waypoint(self, lat_deg: float, lon_deg: float) -> tuple[int, str]:
        """Append a waypoint: (code, reason). Rejected requests change nothing."""
        frame = self.frame
        try:
            if frame is None:
                frame = LocalFrame.at(lat_deg, lon_deg)
            x, y = frame.to_local(lat_deg, lon_deg)
        except GeoError as e:
            return ADD_OUT_OF_RANGE, str(e)
        distance = math.hypot(x, y)
        if distance > self.config.max_waypoint_distance_m:
            return ADD_OUT_OF_RANGE, (
                f"waypoint {lat_deg:.7f}, {lon_deg:.7f} is {distance:.0f} m from the mission "
                f"origin (max {self.config.max_waypoint_distance_m:.0f} m)"
            )
        if self.config.geofence:
            fence, holes = self._fence_in(frame)
            if not inside_polygon(fence, x, y):
                return (
                    ADD_OUT_OF_RANGE,
                    f"waypoint {lat_deg:.7f}, {lon_deg:.7f} is outside the geofence",
                )
            for i, hole in enumerate(holes, 1):
                if inside_polygon(hole, x, y):
                    return (
                        ADD_OUT_OF_RANGE,
                        f"waypoint {lat_deg:.7f}, {lon_deg:.7f} is inside keep-out area {i} "
                        "of the geofence",
                    )
        before = len(self.route)
        try:
            published = self.route.add(x, y)
        except RouteFull as e:
            return ADD_LIST_FULL, str(e)
        if self.frame is None:
            self.frame = frame
            if self.config.geofence:
                self._localise_fence(frame)
        if len(self.route) > before:
            self._geo.append((lat_deg, lon_deg))
        self.topics.waypoint.publish(Waypoint(lat_deg, lon_deg), self._clock())
        if published is not None:
            self._publish(published)
        if self.on_changed is not None:
            self.on_changed()
        return ADD_OK, ""

    def _localise_fence(self, frame: LocalFrame) -> None:
        self._fence_local, self._holes_local = self._fence_in(frame, cached=False)

    def _fence_in(
        self, frame: LocalFrame, cached: bool = True
    ) -> tuple[list[tuple[float, float]], list[list[tuple[float, float]]]]:
        """The geofence and its keep-out rings in `frame` (the mission's: kept)."""
        if cached and frame is self.frame and self._fence_local:
            return self._fence_local, self._holes_local
        fence = [frame.to_local(*p) for p in self.config.geofence]
        holes = [[frame.to_local(*p) for p in h] for h in self.config.geofence_holes]
        return fence, holes

    def clear_waypoints(self) -> None:
        self.route.clear()
        self._geo.clear()
        if self.config.origin is None:
            self.frame = None
            self._fence_local, self._holes_local = [], []
        self.topics.line_segment.publish(INVALID_SEGMENT, self._clock())
        if self.on_cleared is not None:
            self.on_cleared()
        if self.on_changed is not None:
            self.on_changed()

    def restore(
        self,
        origin: tuple[float, float] | None,
        waypoints: Sequence[tuple[float, float]],
        cursor: int,
    ) -> str | None:
        """Load a kept route (after a restart): the kept mission origin unless one is configured,
        the waypoints through the same checks as the MCC's, the cursor. A waypoint the present
        configuration refuses leaves the route empty; the reason is returned (None: restored)."""
        if self.config.origin is None and origin is not None:
            self.frame = LocalFrame.at(*origin)
        for lat, lon in waypoints:
            code, reason = self.add_waypoint(lat, lon)
            if code != ADD_OK:
                self.clear_waypoints()
                return reason
        self.route.select(cursor)
        self.publish_active()
        return None

    @property
    def origin(self) -> tuple[float, float] | None:
        """The mission origin in force (configured, or the first waypoint's), None if none."""
        f = self.frame
        return None if f is None else (f.origin_lat_deg, f.origin_lon_deg)

    def get_waypoints(self) -> list[tuple[float, float]]:
        return list(self._geo)

    def req_line_segment(self) -> Segment | None:
        """Advance the cursor (case 1) and publish the new segment."""
        seg = self.route.advance()
        self._publish(seg)
        return seg

    def publish_active(self) -> None:
        self._publish(self.route.active_segment())

    def _publish(self, seg: Segment | None) -> None:
        if seg is None or self.frame is None:
            self.topics.line_segment.publish(INVALID_SEGMENT, self._clock())
            return
        a = self.frame.to_latlon(*seg.start)
        b = self.frame.to_latlon(*seg.end)
        self.topics.line_segment.publish(
            LineSegment(a[0], a[1], b[0], b[1], seg.next_angle_rad, seg.index), self._clock()
        )
