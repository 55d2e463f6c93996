"""Baseline `stanley`: the Stanley steering law (Hoffmann, Tomlin, Montemerlo, Thrun, ACC 2007).

δ = ψ_e + atan(k·e / (k_soft + v)), e the cross-track error of the front axle, ψ_e the heading
error to the segment, δ clipped to ±δ_max. A skid-steer has no steered axle, so the law drives a
virtual bicycle of wheelbase L: ω = v·tan(δ)/L. Speed: its own plain law, as the paper's
cruise controller (carrot.cruise_speed): the scaled top speed, braking at the vehicle's
deceleration to stop at the last waypoint; no slowing for corners. The planner changes segment
at 5.4's distance. Tuning: docs/precision.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from altar.estimation.measurements import Estimate
from altar.geo import wrap_angle
from altar.guidance.base import STOP, Command, Diagnostics, RouteView
from altar.guidance.carrot import MIN_STEER_SPEED_MPS, cruise_speed, finished, segment_state
from altar.vehicle.params import ROBUROC4, VehicleParams


@dataclass(frozen=True, slots=True)
class StanleyParams:
    #: Cross-track gain (1/s) and softening speed (m/s). Published k = 2.5; the sweep of
    #: bench/sweep_baselines.py chose 5 (k ∈ {0.5, 1, 2.5, 5}, δ_max ∈ {30°, 45°, 60°}).
    k_per_s: float = 5.0
    k_soft_mps: float = 1.0
    #: Virtual wheelbase (m): the vehicle's axle spacing, about half its length.
    wheelbase_m: float = ROBUROC4.length_m / 2.0
    max_steer_rad: float = math.radians(45.0)
    #: The vehicle's: cruise speed and yaw-rate cap at speed scale 1, braking deceleration.
    max_speed_mps: float = ROBUROC4.max_wheel_speed_mps
    max_yaw_rate_radps: float = ROBUROC4.measured_max_yaw_rate_radps
    decel_mps2: float = ROBUROC4.wheel_decel_mps2
    #: The braking profile is read this far ahead: one cycle of the chain's 20 Hz (s).
    speed_lead_s: float = 0.05
    stop_tolerance_m: float = 0.01

    def __post_init__(self) -> None:
        if not (self.k_per_s > 0 and self.k_soft_mps >= 0 and self.wheelbase_m > 0):
            raise ValueError("StanleyParams: k > 0, k_soft ≥ 0 and wheelbase > 0 needed")
        if not 0 < self.max_steer_rad < math.pi / 2:
            raise ValueError(f"StanleyParams.max_steer_rad {self.max_steer_rad!r} not in (0, π/2)")
        if not self.speed_lead_s >= 0.0:
            raise ValueError(f"StanleyParams.speed_lead_s must be ≥ 0, got {self.speed_lead_s!r}")
        for name in ("max_speed_mps", "max_yaw_rate_radps", "decel_mps2", "stop_tolerance_m"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"StanleyParams.{name} must be > 0, got {getattr(self, name)!r}")

    @classmethod
    def for_vehicle(cls, vehicle: VehicleParams) -> StanleyParams:
        """The chosen tuning on this vehicle: its length, top speed, yaw rate, deceleration."""
        return cls(
            wheelbase_m=vehicle.length_m / 2.0,
            max_speed_mps=vehicle.max_wheel_speed_mps,
            max_yaw_rate_radps=vehicle.measured_max_yaw_rate_radps,
            decel_mps2=vehicle.wheel_decel_mps2,
        )


class Stanley:
    name = "stanley"

    def __init__(self, params: StanleyParams | None = None) -> None:
        self.params = params if params is not None else StanleyParams()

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
        seg, pos = state.segment, state.position
        th = estimate.heading_rad
        front = (pos[0] + p.wheelbase_m * math.cos(th), pos[1] + p.wheelbase_m * math.sin(th))
        e_front = seg.cross_track_m(*front)
        v_now = max(0.0, estimate.v_mps)
        psi_e = wrap_angle(seg.direction_rad - th)
        delta = psi_e - math.atan2(p.k_per_s * e_front, p.k_soft_mps + v_now)
        delta = max(-p.max_steer_rad, min(p.max_steer_rad, delta))
        v = cruise_speed(route, state, v_now, p.max_speed_mps, p.decel_mps2, p.speed_lead_s)
        w_cap = route.speed_scale * p.max_yaw_rate_radps
        omega = max(v_now, MIN_STEER_SPEED_MPS) * math.tan(delta) / p.wheelbase_m
        omega = max(-w_cap, min(w_cap, omega))
        diag = Diagnostics(state.cross_track_m, state.distance_m, delta)
        advance = not seg.is_last and state.remaining_m <= seg.change_distance_m
        return Command(v, omega, diag, advance=advance)
