"""Time estimate of a planned route at the default law's speeds (guidance/default.py).

On straights the law drives at its top speed; before each corner it slows at its planning
deceleration to the corner's speed (the corner planner's, at the learnt yaw scale 1: no skid), and
afterwards it speeds up at the wheels' acceleration. The estimate integrates that profile per
segment; corners are taken at their waypoint (their arcs are a little shorter than the polyline).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass

from altar.field.plan import WORKING_KINDS
from altar.guidance.default import PrecisionParams
from altar.planning.corner import turn_speed
from altar.planning.route import Route, RouteParams
from altar.vehicle.params import VehicleParams

XY = tuple[float, float]


@dataclass(frozen=True, slots=True)
class TimeEstimate:
    distance_m: float
    work_time_s: float
    turn_time_s: float
    speed_mps: float  # top speed on straights

    @property
    def total_s(self) -> float:
        return self.work_time_s + self.turn_time_s


@functools.cache
def _corner_speed(turn_deg: int, change_cm: int, cap_cm: int, speed_scale: float) -> float:
    p = PrecisionParams()
    found = turn_speed(
        math.radians(max(turn_deg, 1)),
        change_cm / 100.0,
        max(cap_cm / 100.0, 0.05),
        1.0,
        speed_scale,
        p.limits,
    )
    return found[0] if found is not None else p.limits.min_wheel_speed_mps * 1.5


def _segment_time(
    length: float, v0: float, v1: float, vmax: float, acc: float, dec: float
) -> float:
    """Time over a straight from speed v0 to v1, accelerating / decelerating, capped at vmax."""
    # Peak speed where the acceleration and deceleration profiles meet.
    vp2 = (2.0 * acc * dec * length + dec * v0 * v0 + acc * v1 * v1) / (acc + dec)
    vp = min(vmax, math.sqrt(max(vp2, 0.0)))
    d_acc = max(0.0, (vp * vp - v0 * v0) / (2.0 * acc))
    d_dec = max(0.0, (vp * vp - v1 * v1) / (2.0 * dec))
    cruise = max(0.0, length - d_acc - d_dec)
    t = cruise / vp if vp > 0 else 0.0
    t += (vp - v0) / acc if vp > v0 else 0.0
    t += (vp - v1) / dec if vp > v1 else 0.0
    return t


def estimate_time(
    waypoints: Sequence[XY],
    kinds: Sequence[str],
    vehicle: VehicleParams,
    speed_scale: float = 1.0,
) -> TimeEstimate:
    """Work time (row and headland segments) and turn time (turns and transits), seconds."""
    vmax = PrecisionParams().limits.max_speed_mps * speed_scale
    lengths, times = _profile(waypoints, vehicle, speed_scale)
    work = turn_t = 0.0
    for i, t in enumerate(times):
        if i < len(kinds) and kinds[i] in WORKING_KINDS:
            work += t
        else:
            turn_t += t
    return TimeEstimate(sum(lengths), work, turn_t, vmax)


def segment_times(
    waypoints: Sequence[XY],
    kinds: Sequence[str],
    vehicle: VehicleParams,
    speed_scale: float = 1.0,
) -> list[float]:
    """The estimate per segment (s), for splitting a route by time (altar.fleet). Waypoints
    closer than the route's merge distance count as one: their segment takes 0 s."""
    _, times = _profile(waypoints, vehicle, speed_scale)
    out: list[float] = []
    j = 0
    for i in range(len(waypoints) - 1):
        if math.dist(waypoints[i], waypoints[i + 1]) < RouteParams().merge_distance_m:
            out.append(0.0)
        else:
            out.append(times[j] if j < len(times) else 0.0)
            j += 1
    return out


def _profile(
    waypoints: Sequence[XY], vehicle: VehicleParams, speed_scale: float
) -> tuple[list[float], list[float]]:
    """Per route segment: length (m) and time (s) at the law's speed profile."""
    p = PrecisionParams()
    vmax = p.limits.max_speed_mps * speed_scale
    route = Route()
    for x, y in waypoints:
        route.add(x, y)
    n = len(route) - 1
    if n < 1:
        return [], []
    corner = [0.0] * (n + 1)  # speed at each waypoint
    segs = [route.segment(i) for i in range(n)]
    for i in range(1, n):
        a, b = segs[i - 1], segs[i]
        assert a is not None and b is not None
        turn = math.degrees(math.pi - a.next_angle_rad)
        if turn < 0.5:
            corner[i] = vmax
            continue
        cap = 0.5 * min(a.length_m, b.length_m)
        corner[i] = min(
            vmax,
            _corner_speed(
                round(turn), round(a.change_distance_m * 100), round(cap * 100), speed_scale
            ),
        )
    # Reachable speeds: a backward pass (deceleration) and a forward pass (acceleration).
    acc, dec = vehicle.wheel_accel_mps2, p.decel_mps2
    lengths = [s.length_m for s in segs if s is not None]
    for i in range(n - 1, -1, -1):
        corner[i] = min(corner[i], math.sqrt(corner[i + 1] ** 2 + 2 * dec * lengths[i]))
    for i in range(n):
        corner[i + 1] = min(corner[i + 1], math.sqrt(corner[i] ** 2 + 2 * acc * lengths[i]))
    times = [_segment_time(lengths[i], corner[i], corner[i + 1], vmax, acc, dec) for i in range(n)]
    return lengths, times
