"""What the vehicle needs for a headland turn, from the vehicle parameters and the corner planner.

A turn between two rows is the row's end, a headland leg, and the next row's start: two corners of
about 90°. The default law's corner planner (planning/corner.py) takes at most half of the shorter
adjacent segment for each corner, so a leg shorter than twice the corner's tangent length has no
feasible corner; the leg's shortest feasible length sets which row patterns fit (r.3 forbids the
wheel pairs turning opposite ways, so the vehicle cannot spin on the spot).
"""

from __future__ import annotations

import functools
import itertools
import math
from dataclasses import dataclass

import numpy as np

from altar.planning.corner import CornerLimits, plan_corner
from altar.planning.route import RouteParams
from altar.planning.segments import change_segment_distance
from altar.vehicle.params import VehicleParams

XY = tuple[float, float]

#: The yaw-rate scale the default law plans with before it has learnt the skid (its floor).
PLAN_YAW_SCALE = 0.6


@dataclass(frozen=True, slots=True)
class TurnNeeds:
    """Lengths (m) a headland turn needs."""

    #: Shortest headland leg whose two 90° corners are both feasible.
    min_leg_m: float
    #: How far a row's waypoint lies beyond the worked area: the change-segment distance of a 90°
    #: corner, so the vehicle is still on the row when its implement crosses the headland's edge,
    #: or the corner's tangent length, whichever is longer.
    overrun_m: float
    #: Reach of the body from its centre (half its diagonal): how far past a path a body may sweep.
    body_reach_m: float
    #: Half the body's width: the least distance of a pass from the boundary.
    body_half_width_m: float
    #: How far the body's corners sweep beyond a 90° corner's lines (the outer front corner
    #: swings out as the body turns): with the tracking margin, the least distance of the first
    #: headland pass from the boundary.
    corner_sweep_m: float = 0.0
    #: Room a 90° corner needs from each leg (half of min_leg).
    corner_room_90_m: float = 1.1


def _corner_ok(leg_m: float, limits: CornerLimits, yaw_scale: float) -> float | None:
    """Tangent length of the worse corner of a U-turn with this leg, or None if one fails."""
    row = max(20.0, 4.0 * leg_m)
    a, b, c, d = (0.0, 0.0), (row, 0.0), (row, leg_m), (0.0, leg_m)
    rp = RouteParams()
    x1 = change_segment_distance(math.pi / 2, row, rp.turn_radius_m, rp.min_change_distance_m)
    x2 = change_segment_distance(math.pi / 2, leg_m, rp.turn_radius_m, rp.min_change_distance_m)
    c1 = plan_corner(a, b, c, x1, yaw_scale, 1.0, limits, 0.5 * leg_m)
    c2 = plan_corner(b, c, d, x2, yaw_scale, 1.0, limits, 0.5 * leg_m)
    if c1 is None or c2 is None:
        return None
    return max(c1.tangent_m, c2.tangent_m)


#: Tracking error allowed for in the clearances (m): r.1's tolerance.
TRACKING_MARGIN_M = 0.055


def _body_points(vehicle: VehicleParams, x: float, y: float, h: float) -> list[XY]:
    """The body's corners and points along its sides (a side may pass over a reflex corner's
    vertex with both its ends clear)."""
    hl, hw = vehicle.length_m / 2.0, vehicle.width_m / 2.0
    ch, sh = math.cos(h), math.sin(h)
    out = []
    for i in range(_SIDE_SAMPLES + 1):
        f = -1.0 + 2.0 * i / _SIDE_SAMPLES
        for a, b in ((hl, f * hw), (-hl, f * hw), (f * hl, hw), (f * hl, -hw)):
            out.append((x + ch * a - sh * b, y + sh * a + ch * b))
    return out


_SIDE_SAMPLES = 6


def _excursions(
    vehicle: VehicleParams, limits: CornerLimits, yaw_scale: float, turn_deg: float
) -> tuple[float, float, float]:
    """(outer, inner, tangent) of a left corner of turn_deg at (L, 0) from +x, as planned:
    outer, how far the body reaches right of the entry or the exit line (towards the boundary
    at a convex corner of the field); inner, how far left of both lines at once (past a reflex
    corner's vertex lying that far from both); the corner's tangent length (m)."""
    hw = vehicle.width_m / 2.0
    if turn_deg <= 0.5:
        return hw, hw, 0.0
    leg = 30.0
    th = math.radians(turn_deg)
    rp = RouteParams()
    x1 = change_segment_distance(math.pi - th, leg, rp.turn_radius_m, rp.min_change_distance_m)
    exit_pt = (leg + leg * math.cos(th), leg * math.sin(th))
    c = plan_corner((0.0, 0.0), (leg, 0.0), exit_pt, x1, yaw_scale, 1.0, limits, leg / 2)
    if c is None:
        return hw, hw, 0.0
    nx, ny = math.sin(th), -math.cos(th)  # the exit line's right-hand normal
    outer = inner = hw
    for x, y, h in zip(c.xs, c.ys, c.headings, strict=True):
        for px, py in _body_points(vehicle, x, y, h):
            right_exit = (px - leg) * nx + py * ny
            outer = max(outer, -py, right_exit)
            inner = max(inner, min(py, -right_exit))
    return outer, inner, c.tangent_m


def corner_sweep(vehicle: VehicleParams, limits: CornerLimits, yaw_scale: float) -> float:
    """Largest excursion of the body beyond the lines of a 90° left corner at (L, 0) from +x onto
    +y: past x = L (the exit line) or below y = 0 (the entry line)."""
    return _excursions(vehicle, limits, yaw_scale, 90.0)[0]


#: Turn angles (degrees) at which the body's reach round a corner is tabulated.
SWEEP_ANGLES_DEG = (0.0, 5.0, 10.0, 20.0, 30.0, 45.0, 60.0, 75.0, 90.0, 105.0, 120.0, 135.0, 150.0)


@dataclass(frozen=True, slots=True)
class CornerSweeps:
    """How far the body reaches from a corner's lines as the default law drives it (either side,
    at either yaw scale it plans with), and how far along the lines the turn takes, by angle."""

    angles_deg: tuple[float, ...]
    reach_m: tuple[float, ...]
    tangent_m: tuple[float, ...]

    def reach_at(self, turn_rad: float) -> float:
        return float(np.interp(abs(math.degrees(turn_rad)), self.angles_deg, self.reach_m))

    def tangent_at(self, turn_rad: float) -> float:
        return float(np.interp(abs(math.degrees(turn_rad)), self.angles_deg, self.tangent_m))


@functools.cache
def corner_sweeps(vehicle: VehicleParams, limits: CornerLimits | None = None) -> CornerSweeps:
    lim = limits if limits is not None else CornerLimits()
    reach, tangent = [], []
    for deg in SWEEP_ANGLES_DEG:
        got = [_excursions(vehicle, lim, ys, deg) for ys in (1.0, PLAN_YAW_SCALE)]
        reach.append(max(max(o, i) for o, i, _ in got))
        tangent.append(max(t for _, _, t in got))
    return CornerSweeps(SWEEP_ANGLES_DEG, tuple(reach), tuple(tangent))


@functools.cache
def turn_needs(vehicle: VehicleParams, limits: CornerLimits | None = None) -> TurnNeeds:
    lim = limits if limits is not None else CornerLimits()
    # Coarse steps, then fine ones back from the first feasible leg.
    leg = 0.25
    tangent = _corner_ok(leg, lim, PLAN_YAW_SCALE)
    while tangent is None and leg < 20.0:
        leg += 0.25
        tangent = _corner_ok(leg, lim, PLAN_YAW_SCALE)
    while leg > 0.3:
        shorter = _corner_ok(leg - 0.05, lim, PLAN_YAW_SCALE)
        if shorter is None:
            break
        leg, tangent = leg - 0.05, shorter
    rp = RouteParams()
    x_row = change_segment_distance(math.pi / 2, 1e9, rp.turn_radius_m, rp.min_change_distance_m)
    return TurnNeeds(
        min_leg_m=round(leg, 2),
        overrun_m=max(x_row, tangent or 0.0) + 0.05,
        body_reach_m=math.hypot(vehicle.length_m / 2.0, vehicle.width_m / 2.0),
        body_half_width_m=vehicle.width_m / 2.0,
        corner_sweep_m=max(corner_sweep(vehicle, lim, ys) for ys in (1.0, PLAN_YAW_SCALE))
        + TRACKING_MARGIN_M,
        corner_room_90_m=round(leg, 2) / 2.0,
    )


#: Least room (half the shorter leg) a corner needs, as a multiple of a 90° corner's, by turn
#: angle (degrees). Measured with planning/corner.py at PLAN_YAW_SCALE for the default limits
#: (15°: 0.3 m, 30°: 0.4, 60°: 0.7, 90°: 1.1, 120°: 1.8, 150°: 3.4), rounded up; the planner's
#: own search takes ~50 ms a corner, too slow to ask it for every candidate of a plan.
_ROOM_RATIO = (
    (0.0, 0.0),
    (15.0, 0.3),
    (30.0, 0.4),
    (60.0, 0.7),
    (90.0, 1.0),
    (120.0, 1.7),
    (150.0, 3.2),
    (175.0, 6.5),
)


def corner_room_m(needs: TurnNeeds, turn_rad: float) -> float:
    """Least room (m) the corner planner needs from each leg for a turn of this angle."""
    deg = min(abs(math.degrees(turn_rad)), 175.0)
    for (a0, r0), (a1, r1) in itertools.pairwise(_ROOM_RATIO):
        if deg <= a1:
            return needs.corner_room_90_m * (r0 + (r1 - r0) * (deg - a0) / (a1 - a0))
    return needs.corner_room_90_m * _ROOM_RATIO[-1][1]


def corner_room_array(needs: TurnNeeds, turn_rad: np.ndarray) -> np.ndarray:
    """corner_room_m over an array of turn angles."""
    deg = np.minimum(np.abs(np.degrees(turn_rad)), 175.0)
    xs = [a for a, _ in _ROOM_RATIO]
    ys = [r for _, r in _ROOM_RATIO]
    out: np.ndarray = needs.corner_room_90_m * np.interp(deg, xs, ys)
    return out


def corner_fits(needs: TurnNeeds, turn_rad: float, room_m: float) -> bool:
    """Whether a corner of this angle with this much room (half its shorter leg) is drivable."""
    return room_m >= corner_room_m(needs, turn_rad) - 1e-9
