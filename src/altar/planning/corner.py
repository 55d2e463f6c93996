"""Corner planning: a curvature-continuous turn (clothoid – arc – clothoid) at each waypoint.

Worksheet 5.4 leaves a segment x = r / tan(θ_next/2) before its end so that an arc of the effective
radius r joins the next segment without overshoot. This module makes that turn drivable at speed:
the curvature ramps linearly (a clothoid) at a rate the wheel pairs can follow, the speed is the
highest whose wheel speeds, yaw rate and yaw acceleration fit the vehicle (with the learnt skid),
and the turn must leave its segment late enough that it stays within `entry_offset_m` of the line
up to the change-segment distance (where the next line takes over).

A turn is sampled every `step_m` along its arc length: positions, headings, curvatures.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from altar.vehicle.params import ROBUROC4, VehicleParams

Point = tuple[float, float]


#: The outer wheel pair keeps this below the vehicle's top wheel speed in a turn, so the
#: controller's corrections still have room (m/s).
TURN_WHEEL_HEADROOM_MPS = 0.14


def _turn_wheel_speed(vehicle: VehicleParams) -> float:
    # Rounded to the mm/s of table 4.2, so 2.59 − 0.14 is 2.45 exactly, not 2.4499999999999997.
    return round(vehicle.max_wheel_speed_mps - TURN_WHEEL_HEADROOM_MPS, 3)


@dataclass(frozen=True, slots=True)
class CornerLimits:
    """What bounds a turn (true units). The vehicle's figures come from `for_vehicle`; the
    defaults are the RobuROC4's."""

    half_track_m: float = ROBUROC4.half_track_m
    #: Wheel-pair speed the outer pair may reach in a turn (the top speed less a headroom) (m/s).
    max_wheel_speed_mps: float = _turn_wheel_speed(ROBUROC4)
    #: Least speed of the inner pair (the angular limiter of 5.3 keeps 0.2 m/s) (m/s).
    min_wheel_speed_mps: float = 0.3
    #: Yaw acceleration of the commanded (kinematic) yaw rate the turn may ask for (rad/s²).
    max_yaw_accel_radps2: float = 3.5
    #: The controller's yaw-rate cap at speed scale 1 (table 4.2) (rad/s).
    max_yaw_rate_radps: float = ROBUROC4.measured_max_yaw_rate_radps
    max_speed_mps: float = ROBUROC4.max_wheel_speed_mps
    #: Largest offset from the current line allowed before the change-segment distance (m).
    entry_offset_m: float = 0.008
    step_m: float = 0.01

    def __post_init__(self) -> None:
        for name in (
            "half_track_m",
            "max_wheel_speed_mps",
            "max_yaw_accel_radps2",
            "max_yaw_rate_radps",
            "max_speed_mps",
            "step_m",
        ):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"CornerLimits.{name} must be > 0, got {getattr(self, name)!r}")

    @classmethod
    def for_vehicle(cls, vehicle: VehicleParams) -> CornerLimits:
        """Turn limits of this vehicle: its half track, top speed and measured yaw rate."""
        return cls(
            half_track_m=vehicle.half_track_m,
            max_wheel_speed_mps=_turn_wheel_speed(vehicle),
            max_yaw_rate_radps=vehicle.measured_max_yaw_rate_radps,
            max_speed_mps=vehicle.max_wheel_speed_mps,
        )


@dataclass(frozen=True, slots=True)
class Corner:
    """A planned turn from segment a→b onto b→c, sampled along its arc length."""

    corner: Point
    #: Signed turn (rad, CCW positive) and the straight lengths it takes from each line (m).
    turn_rad: float
    tangent_m: float
    speed_mps: float
    max_curvature_per_m: float
    clothoid_m: float
    xs: tuple[float, ...]
    ys: tuple[float, ...]
    headings: tuple[float, ...]
    curvatures: tuple[float, ...]
    step_m: float

    @property
    def length_m(self) -> float:
        return self.step_m * (len(self.xs) - 1)

    @property
    def start(self) -> Point:
        return self.xs[0], self.ys[0]


@dataclass(frozen=True, slots=True)
class _Shape:
    xs: list[float]
    ys: list[float]
    th: list[float]
    k: list[float]
    tangent: float
    kappa: float
    total: float


def _shape(turn: float, kappa: float, clothoid: float, step: float) -> _Shape | None:
    """Integrate the turn in its own frame (start at the origin heading +x); None if degenerate."""
    a = abs(turn)
    sign = 1.0 if turn >= 0 else -1.0
    if clothoid * kappa >= a:  # two clothoids meet: lower the peak curvature
        kappa = a / clothoid
        arc = 0.0
    else:
        arc = (a - clothoid * kappa) / kappa
    total = 2.0 * clothoid + arc
    n = max(2, math.ceil(total / step))
    ds = total / n

    def k_at(s: float) -> float:
        if s < clothoid:
            return kappa * s / clothoid
        if s > clothoid + arc:
            return kappa * max(0.0, total - s) / clothoid
        return kappa

    xs, ys, th, ks = [0.0], [0.0], [0.0], [0.0]
    x = y = h = 0.0
    for i in range(n):
        s0 = i * ds
        km = k_at(s0 + ds * 0.5)
        hm = h + km * ds * 0.5 * sign
        x += math.cos(hm) * ds
        y += math.sin(hm) * ds
        h += km * ds * sign
        xs.append(x)
        ys.append(y)
        th.append(h)
        ks.append(k_at(s0 + ds) * sign)
    sin_t = math.sin(turn)
    if abs(sin_t) < 1e-6:
        return None
    tangent = y / sin_t
    return _Shape(xs, ys, th, ks, tangent, kappa, total)


def _entry_offset(shape: _Shape, change_m: float) -> float:
    """Offset from the entry line where the along-track distance to the corner is change_m."""
    x_at = shape.tangent - change_m
    if x_at <= 0.0:
        return 0.0
    xs, ys = shape.xs, shape.ys
    for i in range(1, len(xs)):
        if xs[i] >= x_at:
            f = (x_at - xs[i - 1]) / (xs[i] - xs[i - 1]) if xs[i] > xs[i - 1] else 1.0
            return abs(ys[i - 1] + (ys[i] - ys[i - 1]) * f)
    return math.inf  # the turn folds back before reaching the change point


def _curvature_limit(v: float, yaw_scale: float, speed_scale: float, lim: CornerLimits) -> float:
    """Largest path curvature (1/m) drivable at v with the wheel and yaw-rate limits."""
    c = lim.half_track_m
    outer = (lim.max_wheel_speed_mps / v - 1.0) * yaw_scale / c
    inner = (1.0 - lim.min_wheel_speed_mps / v) * yaw_scale / c
    yaw = speed_scale * lim.max_yaw_rate_radps * yaw_scale / v
    return min(outer, inner, yaw)


def _design(
    turn: float,
    v: float,
    change_m: float,
    cap_m: float,
    yaw_scale: float,
    speed_scale: float,
    lim: CornerLimits,
) -> tuple[_Shape, float, float] | None:
    """The best feasible (shape, κ, clothoid length) at speed v, or None."""
    k_max = _curvature_limit(v, yaw_scale, speed_scale, lim)
    if not k_max > 0.05:
        return None
    best: tuple[float, _Shape, float, float] | None = None
    step = max(lim.step_m, 0.02)
    for frac in (1.0, 0.85, 0.7, 0.55, 0.4):
        kappa = k_max * frac
        # Clothoid long enough that the commanded yaw rate ramps at the allowed acceleration.
        clothoid = max(0.05, v * v * kappa / (yaw_scale * lim.max_yaw_accel_radps2))
        shape = _shape(turn, kappa, clothoid, step)
        if shape is None or shape.tangent > cap_m:
            continue
        off = _entry_offset(shape, change_m)
        if off <= lim.entry_offset_m and (best is None or off < best[0] - 1e-4):
            best = (off, shape, kappa, clothoid)
    if best is None:
        return None
    return best[1], best[2], best[3]


def turn_speed(
    turn: float,
    change_m: float,
    cap_m: float,
    yaw_scale: float,
    speed_scale: float,
    lim: CornerLimits,
) -> tuple[float, _Shape, float, float] | None:
    """The highest feasible speed for a turn and its design.

    Feasibility is not monotone in speed (too slow, the inner wheel pair would stop), so a coarse
    descending scan finds the fastest feasible band and a fine one refines it.
    """
    v_hi = lim.max_speed_mps * speed_scale
    v_lo = lim.min_wheel_speed_mps * 1.5
    fine_step = 0.02
    # A feasible band narrower than the coarse step can fall between its samples (a slow
    # vehicle's): only then is the scan repeated at the fine step.
    for coarse in (0.1, fine_step):
        v = v_hi
        while v >= v_lo - 1e-9:
            d = _design(turn, v, change_m, cap_m, yaw_scale, speed_scale, lim)
            if d is not None:
                best = (v, *d)
                fine = v + fine_step
                while fine < min(v + coarse, v_hi + 1e-9):
                    d2 = _design(turn, fine, change_m, cap_m, yaw_scale, speed_scale, lim)
                    if d2 is None:
                        break
                    best = (fine, *d2)
                    fine += fine_step
                return best
            v -= coarse
    return None


def plan_corner(
    a: Point,
    b: Point,
    c: Point,
    change_m: float,
    yaw_scale: float = 1.0,
    speed_scale: float = 1.0,
    limits: CornerLimits | None = None,
    cap_m: float | None = None,
) -> Corner | None:
    """The turn at b from a→b onto b→c, or None when no turn is needed or none fits.

    change_m is the change-segment distance of a→b (5.4); cap_m bounds the straight length the
    turn may take from either line (default: half of the shorter segment).
    """
    lim = limits if limits is not None else CornerLimits()
    h1 = math.atan2(b[1] - a[1], b[0] - a[0])
    h2 = math.atan2(c[1] - b[1], c[0] - b[0])
    turn = math.atan2(math.sin(h2 - h1), math.cos(h2 - h1))
    if abs(turn) < math.radians(0.5):
        return None
    turn = max(-math.radians(175.0), min(math.radians(175.0), turn))
    if cap_m is None:
        cap_m = 0.5 * min(
            math.hypot(b[0] - a[0], b[1] - a[1]), math.hypot(c[0] - b[0], c[1] - b[1])
        )
    ys_scale = max(0.3, min(1.0, yaw_scale))
    found = turn_speed(turn, change_m, cap_m, ys_scale, speed_scale, lim)
    if found is None:
        return None
    v, _, kappa, clothoid = found
    # Resample finely for tracking.
    fine = _shape(turn, kappa, clothoid, lim.step_m)
    if fine is None:
        return None
    tangent = fine.tangent
    sx, sy = b[0] - tangent * math.cos(h1), b[1] - tangent * math.sin(h1)
    ch, sh = math.cos(h1), math.sin(h1)
    xs = tuple(sx + ch * x - sh * y for x, y in zip(fine.xs, fine.ys, strict=True))
    ys = tuple(sy + sh * x + ch * y for x, y in zip(fine.xs, fine.ys, strict=True))
    heads = tuple(h1 + t for t in fine.th)
    n = len(fine.xs) - 1
    return Corner(
        corner=b,
        turn_rad=turn,
        tangent_m=tangent,
        speed_mps=v,
        max_curvature_per_m=fine.kappa,
        clothoid_m=clothoid,
        xs=xs,
        ys=ys,
        headings=heads,
        curvatures=tuple(fine.k),
        step_m=fine.total / n,
    )


#: Shared with the join planner (planning/join.py): the same turn shapes and curvature limits.
turn_shape = _shape
curvature_limit = _curvature_limit
