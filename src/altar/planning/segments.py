"""Segment geometry of worksheet 5.4 and 6.2: the next angle and the change-segment distance."""

from __future__ import annotations

import math
from collections.abc import Sequence

from altar.vehicle.params import ROBUROC4, VehicleParams

Point = tuple[float, float]

#: 5.4 turns on an effective radius of this many minimum radii (the half track c).
EFFECTIVE_RADIUS_HALF_TRACKS = 3


def effective_radius_m(vehicle: VehicleParams) -> float:
    """Effective turning radius of 5.4: three times the vehicle's minimum radius c (m)."""
    return EFFECTIVE_RADIUS_HALF_TRACKS * vehicle.half_track_m


#: The RobuROC4's (m).
EFFECTIVE_RADIUS_M = effective_radius_m(ROBUROC4)
#: Floor of the change-segment distance: r.1's 55 mm, since zero cannot be guaranteed (5.4) (m).
MIN_CHANGE_DISTANCE_M = 0.055


def turn_angle(a: Point, b: Point, c: Point) -> float:
    """How far the path a→b→c turns at b (rad, in (−π, π], positive to the left)."""
    h1 = math.atan2(b[1] - a[1], b[0] - a[0])
    h2 = math.atan2(c[1] - b[1], c[0] - b[0])
    return math.atan2(math.sin(h2 - h1), math.cos(h2 - h1))


def next_angle(a: Point, b: Point, c: Point) -> float:
    """Angle at b between segments a→b and b→c (rad): π = straight on, 0 = turn right back."""
    return math.pi - abs(turn_angle(a, b, c))


def change_segment_distance(
    next_angle_rad: float,
    segment_length_m: float,
    radius_m: float = EFFECTIVE_RADIUS_M,
    floor_m: float = MIN_CHANGE_DISTANCE_M,
) -> float:
    """x = r / tan(θ_next / 2) (eq. 5.6), floored at r.1's 55 mm and capped at half the segment."""
    half = math.tan(next_angle_rad / 2.0)
    x = radius_m / half if half > 1e-12 else math.inf
    return min(max(x, floor_m), segment_length_m / 2.0)


def inside_fence(
    exterior: Sequence[Point], holes: Sequence[Sequence[Point]], x: float, y: float
) -> bool:
    """Inside a geofence: inside its exterior ring and in none of its keep-out rings (holes)."""
    return inside_polygon(exterior, x, y) and not any(inside_polygon(h, x, y) for h in holes)


def inside_polygon(polygon: Sequence[Point], x: float, y: float) -> bool:
    """Even-odd ray casting: is (x, y) inside the polygon (vertices in the same plane, m)?"""
    inside = False
    n = len(polygon)
    for i in range(n):
        (x1, y1), (x2, y2) = polygon[i], polygon[(i + 1) % n]
        if (y1 > y) != (y2 > y) and x < x1 + (y - y1) * (x2 - x1) / (y2 - y1):
            inside = not inside
    return inside
