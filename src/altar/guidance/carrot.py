"""Shared geometry of the baseline laws: the look-ahead point on the route, segment hand-over.

The route a baseline sees is the active segment and the one after it (RouteView), joined at the
waypoint: the look-ahead point is where a circle of the look-ahead radius around the vehicle
leaves that polyline, as pure pursuit defines it (the farthest intersection ahead).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from altar.estimation.measurements import Estimate
from altar.guidance.base import Command, Diagnostics, RouteView
from altar.planning.route import Segment

Point = tuple[float, float]

#: Nav2's defaults are tuned for 0.5 m/s; distances scale with the top speed (m/s).
NAV2_SPEED_MPS = 0.5
#: PP and Stanley steer as if moving at least this fast, so a standing start still turns (m/s).
MIN_STEER_SPEED_MPS = 0.3


def nav2_scaled(nav2_distance_m: float, max_speed_mps: float) -> float:
    """A Nav2 default distance scaled from its 0.5 m/s to this vehicle's top speed (m)."""
    return nav2_distance_m * max_speed_mps / NAV2_SPEED_MPS


def _circle_exit(a: Point, b: Point, c: Point, r: float) -> float | None:
    """Largest t in [0, 1] with |a + t(b − a) − c| = r, or None."""
    dx, dy = b[0] - a[0], b[1] - a[1]
    fx, fy = a[0] - c[0], a[1] - c[1]
    qa = dx * dx + dy * dy
    if qa < 1e-12:
        return None
    qb = 2.0 * (fx * dx + fy * dy)
    qc = fx * fx + fy * fy - r * r
    disc = qb * qb - 4.0 * qa * qc
    if disc < 0.0:
        return None
    t = (-qb + math.sqrt(disc)) / (2.0 * qa)
    return t if 0.0 <= t <= 1.0 else None


def lookahead_point(route: RouteView, position: Point, radius_m: float) -> Point:
    """The look-ahead point on the active and next segments (the end if none is in reach)."""
    seg = route.segment
    assert seg is not None
    pieces: list[tuple[Point, Point]] = []
    # From the vehicle's projection on the active segment, so points behind never count.
    s = seg.length_m - seg.along_track_remaining_m(*position)
    s = max(0.0, min(seg.length_m, s))
    ux = (seg.end[0] - seg.start[0]) / seg.length_m
    uy = (seg.end[1] - seg.start[1]) / seg.length_m
    proj = (seg.start[0] + s * ux, seg.start[1] + s * uy)
    pieces.append((proj, seg.end))
    nxt = route.next_segment
    if nxt is not None:
        pieces.append((nxt.start, nxt.end))
    found: Point | None = None
    for a, b in pieces:
        t = _circle_exit(a, b, position, radius_m)
        if t is not None:
            found = (a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]))
    if found is not None:
        return found
    last = pieces[-1][1]
    if math.hypot(last[0] - position[0], last[1] - position[1]) < radius_m:
        return last
    return proj if math.hypot(proj[0] - position[0], proj[1] - position[1]) > radius_m else seg.end


def lateral_in_vehicle(position: Point, heading_rad: float, point: Point) -> tuple[float, float]:
    """(forward, left) coordinates of a point in the vehicle frame (m)."""
    dx, dy = point[0] - position[0], point[1] - position[1]
    c, s = math.cos(heading_rad), math.sin(heading_rad)
    return c * dx + s * dy, -s * dx + c * dy


def closer_to_next(route: RouteView, position: Point, window_m: float) -> bool:
    """Path pruning as Nav2 does it: the closest path point, searched only within window_m of
    the corner ahead, lies on the next segment (or the active one's end is passed)."""
    seg, nxt = route.segment, route.next_segment
    if seg is None or nxt is None:
        return False
    remaining = seg.along_track_remaining_m(*position)
    if remaining <= 0.0:
        return True
    return remaining < window_m and _distance_to(nxt, position) < _distance_to(seg, position)


def _distance_to(seg: Segment, p: Point) -> float:
    s = seg.length_m - seg.along_track_remaining_m(*p)
    s = max(0.0, min(seg.length_m, s))
    ux = (seg.end[0] - seg.start[0]) / seg.length_m
    uy = (seg.end[1] - seg.start[1]) / seg.length_m
    return math.hypot(p[0] - seg.start[0] - s * ux, p[1] - seg.start[1] - s * uy)


def pursuit_curvature(forward_m: float, left_m: float, lookahead_m: float) -> float:
    """Pure pursuit's κ = 2y/L² to the look-ahead point (1/m).

    A point behind the vehicle (a start facing away) gets the tightest arc of the look-ahead,
    2/L, towards its side: the formula alone would drive straight away from a point dead astern.
    """
    d2 = forward_m * forward_m + left_m * left_m
    if d2 < 1e-12:
        return 0.0
    if forward_m < 0.0:
        return math.copysign(2.0 / max(lookahead_m, 1e-3), left_m if left_m != 0.0 else 1.0)
    return 2.0 * left_m / d2


@dataclass(frozen=True, slots=True)
class SegmentState:
    """Where the vehicle is on the active segment, as every baseline needs it (m)."""

    segment: Segment
    position: Point
    remaining_m: float  # along-track distance left to the end
    distance_m: float  # straight-line distance to the end
    cross_track_m: float


def segment_state(route: RouteView, estimate: Estimate) -> SegmentState | None:
    seg = route.segment
    if seg is None:
        return None
    pos = (estimate.x_m, estimate.y_m)
    return SegmentState(
        seg,
        pos,
        seg.along_track_remaining_m(*pos),
        math.hypot(seg.end[0] - pos[0], seg.end[1] - pos[1]),
        seg.cross_track_m(*pos),
    )


def distance_to_route_end(route: RouteView, state: SegmentState) -> float:
    """Path length left to the last waypoint once it is in view, else +∞ (m).

    A baseline sees the active segment and the next (RouteView), so the end is known from the
    segment before the last one on: the rest of this segment plus the last one's length.
    """
    nxt = route.next_segment
    if state.segment.is_last:
        return max(0.0, state.remaining_m)
    if nxt is not None and nxt.is_last:
        return max(0.0, state.remaining_m) + nxt.length_m
    return math.inf


def cruise_speed(
    route: RouteView,
    state: SegmentState,
    speed_mps: float,
    max_speed_mps: float,
    decel_mps2: float,
    lead_s: float,
) -> float:
    """A plain speed law: cruise at the scaled top speed, and brake at a constant deceleration
    so the speed reaches zero at the last waypoint: v = √(2·a·d). d is read where the vehicle
    will be lead_s later (one control cycle: a command holds until the next), else the braking
    starts a cycle late and the vehicle overruns the waypoint by about v·lead_s."""
    d = distance_to_route_end(route, state) - speed_mps * lead_s
    return min(route.speed_scale * max_speed_mps, math.sqrt(2.0 * decel_mps2 * max(0.0, d)))


def finished(state: SegmentState, stop_tolerance_m: float) -> Command | None:
    """The stopping rule at the last waypoint (as the helmsman's): stop once this close."""
    if state.segment.is_last and state.remaining_m <= stop_tolerance_m:
        return Command(0.0, 0.0, Diagnostics(state.cross_track_m, state.distance_m), finished=True)
    return None


@dataclass(frozen=True, slots=True)
class Pursuit:
    """Pure pursuit's geometry: the look-ahead, its point, the curvature that reaches it."""

    lookahead_m: float
    aim: Point
    forward_m: float
    left_m: float
    curvature_per_m: float


def pursue(
    route: RouteView,
    state: SegmentState,
    heading_rad: float,
    speed_mps: float,
    lookahead_time_s: float,
    min_lookahead_m: float,
    max_lookahead_m: float,
) -> Pursuit:
    """Look-ahead L = clamp(t·v, L_min, L_max), its point on the route and κ = 2y/L²."""
    look = min(max_lookahead_m, max(min_lookahead_m, lookahead_time_s * speed_mps))
    aim = lookahead_point(route, state.position, look)
    fwd, left = lateral_in_vehicle(state.position, heading_rad, aim)
    return Pursuit(look, aim, fwd, left, pursuit_curvature(fwd, left, look))
