"""Baseline `pure_pursuit`: Coulter's pure pursuit (CMU-RI-TR-92-01) with a speed-scaled look-ahead.

Curvature to the look-ahead point: κ = 2·y / L², y its lateral offset in the vehicle frame and
L = clamp(t_la · v, L_min, L_max) the look-ahead distance; ω = v·κ. Speed: its own plain law,
as the method leaves it (carrot.cruise_speed): the scaled top speed, braking at the vehicle's
deceleration to stop at the last waypoint; no slowing for corners. The planner changes segment at
5.4's distance. Tuning: docs/precision.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from altar.estimation.measurements import Estimate
from altar.guidance.base import STOP, Command, Diagnostics, RouteView
from altar.guidance.carrot import (
    MIN_STEER_SPEED_MPS,
    cruise_speed,
    finished,
    nav2_scaled,
    pursue,
    segment_state,
)
from altar.vehicle.params import ROBUROC4, VehicleParams


@dataclass(frozen=True, slots=True)
class PurePursuitParams:
    #: Look-ahead time (s) and bounds (m). Start: Nav2's 1.5 s, 0.3–0.9 m at 0.5 m/s, L_max
    #: scaled to the vehicle's top speed; bench/sweep_baselines.py chose t = 0.5 s, L_min = 1.0 m.
    lookahead_time_s: float = 0.5
    min_lookahead_m: float = 1.0
    max_lookahead_m: float = nav2_scaled(0.9, ROBUROC4.max_wheel_speed_mps)
    #: The vehicle's: cruise speed and yaw-rate cap at speed scale 1, braking deceleration.
    max_speed_mps: float = ROBUROC4.max_wheel_speed_mps
    max_yaw_rate_radps: float = ROBUROC4.measured_max_yaw_rate_radps
    decel_mps2: float = ROBUROC4.wheel_decel_mps2
    #: The braking profile is read this far ahead: one cycle of the chain's 20 Hz (s).
    speed_lead_s: float = 0.05
    stop_tolerance_m: float = 0.01

    def __post_init__(self) -> None:
        if not (0 < self.min_lookahead_m <= self.max_lookahead_m and self.lookahead_time_s > 0):
            raise ValueError("PurePursuitParams: need 0 < min ≤ max look-ahead and time > 0")
        if not self.speed_lead_s >= 0.0:
            raise ValueError(
                f"PurePursuitParams.speed_lead_s must be ≥ 0, got {self.speed_lead_s!r}"
            )
        for name in ("max_speed_mps", "max_yaw_rate_radps", "decel_mps2", "stop_tolerance_m"):
            if not getattr(self, name) > 0.0:
                raise ValueError(
                    f"PurePursuitParams.{name} must be > 0, got {getattr(self, name)!r}"
                )

    @classmethod
    def for_vehicle(cls, vehicle: VehicleParams) -> PurePursuitParams:
        """The chosen tuning on this vehicle: its top speed, yaw rate and deceleration."""
        return cls(
            # Never below the chosen minimum, however slow the vehicle.
            max_lookahead_m=max(
                cls().min_lookahead_m, nav2_scaled(0.9, vehicle.max_wheel_speed_mps)
            ),
            max_speed_mps=vehicle.max_wheel_speed_mps,
            max_yaw_rate_radps=vehicle.measured_max_yaw_rate_radps,
            decel_mps2=vehicle.wheel_decel_mps2,
        )


class PurePursuit:
    name = "pure_pursuit"

    def __init__(self, params: PurePursuitParams | None = None) -> None:
        self.params = params if params is not None else PurePursuitParams()

    def reset(self) -> None:
        """Stateless."""

    def step(self, t_s: float, estimate: Estimate, route: RouteView) -> Command:
        state = segment_state(route, estimate)
        if state is None:
            return STOP
        p = self.params
        done = finished(state, p.stop_tolerance_m)
        if done is not None:
            return done
        v_now = max(0.0, estimate.v_mps)
        pp = pursue(
            route,
            state,
            estimate.heading_rad,
            v_now,
            p.lookahead_time_s,
            p.min_lookahead_m,
            p.max_lookahead_m,
        )
        v = cruise_speed(route, state, v_now, p.max_speed_mps, p.decel_mps2, p.speed_lead_s)
        w_cap = route.speed_scale * p.max_yaw_rate_radps
        omega = max(-w_cap, min(w_cap, max(v_now, MIN_STEER_SPEED_MPS) * pp.curvature_per_m))
        diag = Diagnostics(
            state.cross_track_m,
            state.distance_m,
            math.atan2(pp.left_m, pp.forward_m),
            pp.aim[0],
            pp.aim[1],
        )
        seg = state.segment
        advance = not seg.is_last and state.remaining_m <= seg.change_distance_m
        return Command(v, omega, diag, advance=advance)
