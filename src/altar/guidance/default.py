"""The project's default guidance law (`default`): planned corners, a speed profile, LOS tracking.

What it adds to the worksheets' helmsman, each for a cause 8.3 and 5.5 name:
- Corner planning: at every waypoint a curvature-continuous turn (planning/corner.py) that leaves
  the line at the last moment the vehicle can still join the next one without overshoot; the
  controller moves the planner on itself (Command.advance) at the middle of the turn.
- A speed profile: before a turn the speed falls, at 73 % of the deceleration the base can do, to
  the turn's speed; to the last waypoint it falls on the same profile, ending in a short linear
  approach so the stop lands within millimetres.
- Tracking: line-of-sight steering to the path (the aim point a speed-scaled distance ahead) plus
  the path curvature as feed-forward, with integral action gated near straight lines so a constant
  disturbance leaves no offset.
- Slip adaptation: the yaw rate asked of the base is divided by the estimator's learnt yaw-rate
  scale (1 − skid), and corners are planned with it (conservatively while it is still unknown).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

from altar.estimation.measurements import Estimate
from altar.geo import wrap_angle
from altar.guidance.base import NO_DIAGNOSTICS, STOP, Command, Diagnostics, RouteView
from altar.guidance.path import CornerPiece, LinePiece, PathPoint, Piece, lateral_error
from altar.planning.corner import Corner, CornerLimits, plan_corner, turn_speed
from altar.planning.join import JoinParams, plan_join
from altar.planning.route import Segment
from altar.vehicle.params import ROBUROC4, VehicleParams


@dataclass(frozen=True, slots=True)
class PrecisionParams:
    """Tunables of the default law (true units)."""

    limits: CornerLimits = field(default_factory=CornerLimits)
    #: Joining a line from off it (planning/join.py).
    join: JoinParams = field(default_factory=JoinParams)
    #: Off the path by more than these, a new joining path is planned from where it stands
    #: (m, rad), at most once per replan_interval_s: the tracker works only near its path.
    replan_offset_m: float = 0.25
    replan_heading_rad: float = 0.6
    replan_interval_s: float = 0.5
    #: After a join, its speed is held this far along the line (m).
    join_settle_m: float = 1.0
    #: While the tracking is unsettled (lateral or heading error beyond these, m and rad) the
    #: speed rises at most at this acceleration (m/s²), half the base's: a skid-steer speeds up
    #: both wheel pairs at the base's limit, so at full acceleration its yaw rate cannot change;
    #: the heading loop then lags by ~0.3 s and weaves (±0.16 m after a corner whose ground
    #: changed under it, in study draws). Half leaves the other half to the yaw rate.
    settle_xte_m: float = 0.03
    settle_heading_rad: float = 0.1
    unsettled_accel_mps2: float = 0.5 * ROBUROC4.wheel_accel_mps2
    #: The least time a speed-up is granted for (the chain's control period) (s): a first
    #: step (dt = 0) or a short one must still let the speed rise.
    min_step_s: float = 0.05
    #: A join should end this far before the segment hands over (m).
    join_margin_m: float = 0.5
    #: Line-of-sight distance: max(min, speed × time) (m, s).
    lookahead_min_m: float = 0.7
    lookahead_time_s: float = 0.4
    #: Heading gain per metre travelled: ω_fb = gain · max(v, v_floor) · heading error.
    heading_gain_per_m: float = 3.0
    heading_gain_floor_mps: float = 0.6
    #: Curvature feed-forward taken this far ahead in time, for the base's lag (s).
    feedforward_lead_s: float = 0.08
    #: Integral action: gain (1/m), active only within gate_m of a straight line, clamped (m).
    integral_gain_per_m: float = 0.5
    integral_gate_m: float = 0.05
    integral_limit_m: float = 0.03
    #: Planning deceleration (m/s²), below the base's 2.73 m/s².
    decel_mps2: float = 2.0
    #: Final approach: v = stop_gain · distance near the end (1/s), stop within tolerance (m).
    stop_gain_per_s: float = 5.0
    stop_tolerance_m: float = 0.003
    #: The least speed of the final approach (m/s), above a side slope's creep.
    approach_floor_mps: float = 0.05
    #: The speed target is read this far ahead in time (one control cycle) (s).
    speed_lead_s: float = 0.05
    #: Heading errors beyond these start / fully slow the vehicle to turn tightly (rad).
    slow_heading_error_rad: float = 0.35
    full_slow_heading_error_rad: float = 0.9
    #: The yaw-rate scale assumed in planning is the learnt one minus this many sigmas.
    slip_plan_sigmas: float = 2.0
    max_yaw_rate_radps: float = ROBUROC4.measured_max_yaw_rate_radps
    #: Let the speed rise on a corner's exit clothoid as its curvature falls. Off: the base
    #: cannot both speed up and unwind the yaw rate that fast; the lag excites an oscillation.
    accelerate_on_exit: bool = False

    @classmethod
    def for_vehicle(cls, vehicle: VehicleParams) -> PrecisionParams:
        """The law's defaults with the configured vehicle's limits; the planning decelerations
        keep their margin below the vehicle's own (the RobuROC4's 2.73 m/s² gives 2.0), the
        unsettled acceleration its share of the vehicle's."""
        d = cls()
        brake = vehicle.wheel_decel_mps2 / ROBUROC4.wheel_decel_mps2
        speed_up = vehicle.wheel_accel_mps2 / ROBUROC4.wheel_accel_mps2
        return cls(
            limits=CornerLimits.for_vehicle(vehicle),
            join=replace(d.join, decel_mps2=d.join.decel_mps2 * brake),
            decel_mps2=d.decel_mps2 * brake,
            unsettled_accel_mps2=d.unsettled_accel_mps2 * speed_up,
            max_yaw_rate_radps=vehicle.measured_max_yaw_rate_radps,
        )

    def __post_init__(self) -> None:
        for name in (
            "lookahead_min_m",
            "heading_gain_per_m",
            "decel_mps2",
            "stop_gain_per_s",
            "stop_tolerance_m",
            "max_yaw_rate_radps",
            "unsettled_accel_mps2",
            "min_step_s",
        ):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"PrecisionParams.{name} must be > 0, got {getattr(self, name)!r}")


def _yaw_scales(est: Estimate, p: PrecisionParams) -> tuple[float, float]:
    """(scale to divide commands by, conservative scale to plan with)."""
    s = min(1.2, max(0.5, est.yaw_rate_scale))
    plan = s - p.slip_plan_sigmas * est.yaw_rate_scale_sigma
    return s, min(1.0, max(0.6, plan))


def _unsettled_speed(
    v_mps: float,
    v_now_mps: float,
    dt_s: float,
    xte_m: float,
    heading_error_rad: float,
    p: PrecisionParams,
) -> float:
    """Off the path, speed up gently, so the wheels keep acceleration for the yaw rate."""
    if abs(xte_m) <= p.settle_xte_m and abs(heading_error_rad) <= p.settle_heading_rad:
        return v_mps
    return min(v_mps, v_now_mps + p.unsettled_accel_mps2 * max(dt_s, p.min_step_s))


def stop_speed(distance_m: float, p: PrecisionParams) -> float:
    """Speed allowed at distance_m before a full stop: decel profile, linear at the very end."""
    d = max(0.0, distance_m)
    return min(math.sqrt(2.0 * p.decel_mps2 * d), p.stop_gain_per_s * d)


class PrecisionGuidance:
    """The `default` controller."""

    name = "precision"

    def __init__(self, params: PrecisionParams | None = None) -> None:
        self.params = params if params is not None else PrecisionParams()
        self.reset()

    def reset(self) -> None:
        self._key: tuple[object, ...] | None = None
        self._seg_index = -1
        self._corner_in: Corner | None = None
        self._corner_out: Corner | None = None
        self._out_plan_scale = 0.0
        self._out_plan_t = -math.inf
        self._pieces: list[Piece] = []
        self._piece = 0
        self._s = 0.0
        self._integral = 0.0
        self._t_prev: float | None = None
        self._next_turn_cache: dict[tuple[int, int, int], float] = {}
        self._join: Corner | None = None
        self._replanned_t = -math.inf
        #: A re-plan in the turn onto the next segment joins that segment after the hand-over.
        self._join_next = False
        #: The vehicle has been on this segment's line, heading along it (what the metrics
        #: call acquired): a re-plan from here must not count on a fresh start.
        self._joined = False

    # --- planning -----------------------------------------------------------------------------
    def _plan_out(
        self, seg: Segment, nxt: Segment | None, plan_scale: float, speed_scale: float
    ) -> Corner | None:
        if nxt is None or seg.is_last:
            return None
        cap = 0.5 * min(seg.length_m, nxt.length_m)
        return plan_corner(
            seg.start,
            seg.end,
            nxt.end,
            seg.change_distance_m,
            plan_scale,
            speed_scale,
            self.params.limits,
            cap,
        )

    def _rebuild(self, seg: Segment) -> None:
        start = seg.start if self._corner_in is None else self._corner_in_end()
        if self._join is not None:
            start = self._join.corner
        end = seg.end if self._corner_out is None else self._corner_out.start
        pieces: list[Piece] = []
        if self._join is not None:
            pieces.append(CornerPiece(self._join))
        elif self._corner_in is not None:
            pieces.append(CornerPiece(self._corner_in))
        pieces.append(LinePiece(start, end))
        if self._corner_out is not None:
            pieces.append(CornerPiece(self._corner_out))
        self._pieces = pieces

    def _corner_in_end(self) -> tuple[float, float]:
        assert self._corner_in is not None
        return self._corner_in.xs[-1], self._corner_in.ys[-1]

    def _on_out(self) -> bool:
        if not self._pieces:
            return False
        piece = self._pieces[self._piece]
        return isinstance(piece, CornerPiece) and piece.corner is self._corner_out

    def _plan_join(self, t: float, est: Estimate, seg: Segment, route: RouteView) -> None:
        """Plan a path from the pose onto the segment's line (None when already on it).

        With the learnt yaw-rate scale, not the conservative one corners are planned with: a
        join starts where the skid is least known, and a vehicle that turns wider than planned
        is re-planned from where it stands."""
        self._replanned_t = t
        along = (est.x_m - seg.start[0]) * math.cos(seg.direction_rad) + (
            est.y_m - seg.start[1]
        ) * math.sin(seg.direction_rad)
        if self._corner_out is not None:
            co = self._corner_out.start
            limit = (co[0] - seg.start[0]) * math.cos(seg.direction_rad) + (
                co[1] - seg.start[1]
            ) * math.sin(seg.direction_rad)
        else:
            limit = seg.length_m
        if not seg.is_last:
            # Join before the next segment takes over (5.4's distance), with room to settle.
            limit = min(limit, seg.length_m - seg.change_distance_m) - self.params.join_margin_m
        self._join = plan_join(
            est.x_m,
            est.y_m,
            est.heading_rad,
            max(0.0, est.v_mps),
            seg.start,
            seg.direction_rad,
            limit - along,
            _yaw_scales(est, self.params)[0],
            route.speed_scale,
            self.params.limits,
            self.params.join,
            self._joined,
        )
        if self._join is not None and self._corner_out is not None:
            co = self._corner_out.start
            jx, jy = self._join.corner
            end_along = (jx - seg.start[0]) * math.cos(seg.direction_rad) + (
                jy - seg.start[1]
            ) * math.sin(seg.direction_rad)
            if end_along > limit:
                # Joined past the planned corner's start: hand over by 5.4's distance instead.
                self._corner_out = None
        self._rebuild(seg)
        self._piece, self._s = 0, 0.0

    def _sync(self, t: float, est: Estimate, route: RouteView, plan_scale: float) -> None:
        seg = route.segment
        assert seg is not None
        nxt = route.next_segment
        key = (seg.index, seg.start, seg.end, nxt.end if nxt is not None else None)
        if key == self._key:
            # Re-plan the corner ahead while it has not begun, if the learnt slip moved.
            if (
                self._corner_out is not None
                and not self._on_out()
                and abs(plan_scale - self._out_plan_scale) > 0.03
                and t - self._out_plan_t > 0.5
            ):
                piece, s = self._piece, self._s
                self._set_out(t, seg, nxt, plan_scale, route.speed_scale)
                self._piece, self._s = min(piece, len(self._pieces) - 1), s
            return
        carried = (
            self._key is not None
            and seg.index == self._seg_index + 1
            and self._corner_out is not None
            and self._corner_out.corner == seg.start
            and not self._join_next
        )
        self._join_next = False
        self._joined = False
        on_out = carried and self._on_out()
        s = self._s
        self._corner_in = self._corner_out if carried else None
        self._join = None
        self._key = key
        self._seg_index = seg.index
        self._integral = 0.0
        self._set_out(t, seg, nxt, plan_scale, route.speed_scale)
        self._piece, self._s = 0, (s if on_out else 0.0)
        if not carried:
            # A first segment, a resume or a route changed under the vehicle: join from the pose.
            self._plan_join(t, est, seg, route)

    def _set_out(
        self, t: float, seg: Segment, nxt: Segment | None, plan_scale: float, speed_scale: float
    ) -> None:
        self._corner_out = self._plan_out(seg, nxt, plan_scale, speed_scale)
        self._out_plan_scale = plan_scale
        self._out_plan_t = t
        self._rebuild(seg)

    # --- tracking -----------------------------------------------------------------------------
    def _locate(self, x: float, y: float) -> tuple[PathPoint, float]:
        """Advance along the pieces to the vehicle's projection: (path point, lateral error)."""
        pieces = self._pieces
        i, s = self._piece, self._s
        s = pieces[i].project(x, y, s)
        while s > pieces[i].length_m and i + 1 < len(pieces):
            i += 1
            s = pieces[i].project(x, y, 0.0)
        self._piece, self._s = i, s
        pt = pieces[i].at(s)
        return pt, lateral_error(pt, x, y)

    def _distance_to_piece(self, j: int) -> float:
        """Path length from the vehicle's projection to the start of piece j (m)."""
        d = self._pieces[self._piece].length_m - self._s
        for k in range(self._piece + 1, j):
            d += self._pieces[k].length_m
        return d

    def _curvature_ahead(self, ahead_m: float) -> float:
        i, s = self._piece, self._s + ahead_m
        pieces = self._pieces
        while s > pieces[i].length_m and i + 1 < len(pieces):
            s -= pieces[i].length_m
            i += 1
        return pieces[i].at(s).curvature_per_m

    def _corner_speed_at(self, piece: CornerPiece, s: float, plan_scale: float) -> float:
        """Speed allowed at arc length s of a corner: its speed, rising on the way out."""
        corner = piece.corner
        if not self.params.accelerate_on_exit or s < corner.length_m - corner.clothoid_m:
            return corner.speed_mps
        lim = self.params.limits
        k = abs(piece.at(s).curvature_per_m) if s < corner.length_m else 0.0
        return max(
            corner.speed_mps, lim.max_wheel_speed_mps / (1.0 + lim.half_track_m * k / plan_scale)
        )

    def _next_turn_speed(self, nxt: Segment, plan_scale: float, speed_scale: float) -> float:
        """Approximate speed of the corner at the end of the next segment (its far side unknown)."""
        turn = math.pi - nxt.next_angle_rad
        key = (round(turn * 50), round(plan_scale * 50), round(speed_scale * 50))
        v = self._next_turn_cache.get(key)
        if v is None:
            found = turn_speed(
                max(turn, math.radians(0.5)),
                nxt.change_distance_m,
                nxt.length_m * 0.5,
                plan_scale,
                speed_scale,
                self.params.limits,
            )
            v = found[0] if found is not None else self.params.limits.min_wheel_speed_mps * 1.5
            self._next_turn_cache[key] = v
        return v

    def _speed_target(
        self, est: Estimate, seg: Segment, route: RouteView, plan_scale: float
    ) -> float:
        p = self.params
        v_max = route.speed_scale * p.limits.max_speed_mps
        lead = max(0.0, est.v_mps) * p.speed_lead_s
        a = p.decel_mps2
        v = v_max
        piece = self._pieces[self._piece]
        if isinstance(piece, CornerPiece):
            v = min(v, self._corner_speed_at(piece, self._s + lead, plan_scale))
        elif self._join is not None and self._piece == 1 and self._s < p.join_settle_m:
            # Hold the join's speed a little onto the line: leaving the turn's small errors
            # behind at the join speed, not while speeding up to the top speed.
            v = min(v, self._join.speed_mps)
        for j in range(self._piece + 1, len(self._pieces)):
            pj = self._pieces[j]
            if isinstance(pj, CornerPiece):
                d = max(0.0, self._distance_to_piece(j) - lead)
                v = min(v, math.sqrt(pj.corner.speed_mps**2 + 2.0 * a * d))
        if seg.is_last:
            d_end = seg.along_track_remaining_m(est.x_m, est.y_m) - lead
            v = min(v, stop_speed(d_end, p))
        else:
            nxt = route.next_segment
            out = self._corner_out
            if nxt is not None and out is None and nxt.is_last:
                d_end = seg.along_track_remaining_m(est.x_m, est.y_m) + nxt.length_m - lead
                v = min(v, stop_speed(d_end, p))
            elif nxt is not None and out is not None:
                j = len(self._pieces) - 1
                beyond = (
                    self._distance_to_piece(j) + out.length_m + nxt.length_m - 2 * out.tangent_m
                )
                if nxt.is_last:
                    v = min(v, stop_speed(beyond + out.tangent_m - lead, p))
                else:
                    v_next = self._next_turn_speed(nxt, plan_scale, route.speed_scale)
                    d = beyond - 1.3 * nxt.change_distance_m - lead
                    v = min(v, math.sqrt(v_next**2 + 2.0 * a * max(0.0, d)))
        return v

    # --- the law ------------------------------------------------------------------------------
    def step(self, t_s: float, estimate: Estimate, route: RouteView) -> Command:
        seg = route.segment
        if seg is None:
            return STOP
        p = self.params
        scale, plan_scale = _yaw_scales(estimate, p)
        self._sync(t_s, estimate, route, plan_scale)
        dt = 0.0 if self._t_prev is None else max(0.0, min(0.2, t_s - self._t_prev))
        self._t_prev = t_s
        x, y, th = estimate.x_m, estimate.y_m, estimate.heading_rad
        v_now = max(0.0, estimate.v_mps)
        if not self._joined:
            self._joined = (
                abs(seg.cross_track_m(x, y)) <= p.join.acquire_m
                and math.cos(th - seg.direction_rad) > 0.0
                and v_now > 0.05
            )
        pt, e = self._locate(x, y)
        off = abs(e) > p.replan_offset_m
        if self._on_out():
            # In the turn onto the next segment, only a real offset counts (a skid the corner
            # was not planned for): hand over and join that segment from where the vehicle is.
            # The chain steps again at once on the next segment, so this command is not driven.
            if (
                off
                and route.next_segment is not None
                and t_s - self._replanned_t >= p.replan_interval_s
            ):
                self._join_next = True
                return Command(0.0, 0.0, NO_DIAGNOSTICS, advance=True)
        elif (
            off or abs(wrap_angle(pt.heading_rad - th)) > p.replan_heading_rad
        ) and t_s - self._replanned_t >= p.replan_interval_s:
            # Far off the path (pushed, a route changed under it): a new join from here.
            self._plan_join(t_s, estimate, seg, route)
            pt, e = self._locate(x, y)
        piece = self._pieces[self._piece]

        remaining = seg.along_track_remaining_m(x, y)
        diag_xte = seg.cross_track_m(x, y)
        if seg.is_last and remaining <= p.stop_tolerance_m:
            diag = Diagnostics(diag_xte, math.hypot(seg.end[0] - x, seg.end[1] - y), 0.0)
            return Command(0.0, 0.0, diag, finished=True)

        # Hand the route over in the middle of the corner (the controller planned it).
        # Without a planned corner (straight on, or none fits) 5.4's distance hands over.
        if self._corner_out is None:
            advance = not seg.is_last and remaining <= seg.change_distance_m
        else:
            advance = (
                not seg.is_last
                and isinstance(piece, CornerPiece)
                and piece.corner is self._corner_out
                and self._s >= piece.length_m * 0.5
            )

        # Gated integral of the lateral error over distance travelled, straight lines only.
        if isinstance(piece, LinePiece) and abs(e) < p.integral_gate_m:
            self._integral += e * v_now * dt
            lim = p.integral_limit_m / max(p.integral_gain_per_m, 1e-9)
            self._integral = max(-lim, min(lim, self._integral))
        e_eff = e + p.integral_gain_per_m * self._integral

        look = max(p.lookahead_min_m, v_now * p.lookahead_time_s)
        ref = pt.heading_rad - math.atan2(e_eff, look)
        err = wrap_angle(ref - th)
        kappa_ff = self._curvature_ahead(v_now * p.feedforward_lead_s)
        gain = p.heading_gain_per_m * max(v_now, p.heading_gain_floor_mps)
        omega_true = v_now * kappa_ff + gain * err
        w_cap = route.speed_scale * p.max_yaw_rate_radps
        omega_true = max(-w_cap, min(w_cap, omega_true))

        v = self._speed_target(estimate, seg, route, plan_scale)
        if seg.is_last:
            # Creep on at least this fast to the end: a slope's drift (which the wheels do not
            # see) must not hold the vehicle short of it for ever.
            v = max(v, p.approach_floor_mps)
        # A large heading error (a start facing away): slow down to turn tightly.
        big = abs(err)
        if big > p.slow_heading_error_rad:
            cl = p.limits
            v_turn = cl.min_wheel_speed_mps + cl.half_track_m * w_cap / scale
            f = min(
                1.0,
                (big - p.slow_heading_error_rad)
                / (p.full_slow_heading_error_rad - p.slow_heading_error_rad),
            )
            v = min(v, v + (min(v, v_turn) - v) * f)
        v = _unsettled_speed(v, v_now, dt, e, err, p)
        omega_cmd = omega_true / scale

        aim = self._pieces[self._piece].at(self._s + look)
        diag = Diagnostics(
            diag_xte,
            math.hypot(seg.end[0] - x, seg.end[1] - y),
            err,
            aim.x_m,
            aim.y_m,
        )
        return Command(v, omega_cmd, diag, advance=advance)
