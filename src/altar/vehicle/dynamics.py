"""The resulting model of worksheet 4.4: constant acceleration per wheel pair.

A command (true v, ω) is clipped to the base's input limits, turned into wheel-pair targets
(eq. 4.7–4.8), saturated per pair (4.3), and each pair moves towards its target at the constant
acceleration (speeding up) or deceleration (slowing down) of table 4.2's forward test. Skid is
a fraction of the kinematic yaw rate lost (the scenario's `yaw_slip`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from altar.vehicle.kinematics import saturate_wheels, wheel_speeds
from altar.vehicle.params import VehicleParams


@dataclass(frozen=True, slots=True)
class VehicleState:
    """True pose and wheel-pair speeds of the centre of the vehicle (ENU m, rad CCW from east)."""

    x_m: float = 0.0
    y_m: float = 0.0
    heading_rad: float = 0.0
    v_left_mps: float = 0.0
    v_right_mps: float = 0.0

    def speeds(self, half_track_m: float, yaw_slip: float = 0.0) -> tuple[float, float]:
        """True (v, ω) of the centre, with the given yaw slip."""
        v = (self.v_left_mps + self.v_right_mps) / 2.0
        omega = (self.v_right_mps - self.v_left_mps) / (2.0 * half_track_m) * (1.0 - yaw_slip)
        return v, omega


def wheel_targets(v_mps: float, omega_radps: float, p: VehicleParams) -> tuple[float, float]:
    """Wheel-pair targets the base aims for, given a true-unit command."""
    lim_v = p.max_linear_input_mps
    lim_w = p.max_angular_input_radps
    v = max(-lim_v, min(lim_v, v_mps))
    w = max(-lim_w, min(lim_w, omega_radps))
    vl, vr = wheel_speeds(v, w, p.half_track_m)
    return saturate_wheels(vl, vr, p.max_wheel_speed_mps)


def _approach(current: float, target: float, dt: float, p: VehicleParams) -> float:
    """Move one wheel pair's speed towards its target at constant acceleration/deceleration."""
    if current == target:
        return current
    speeding_up = abs(target) > abs(current) and current * target >= 0.0
    rate = p.wheel_accel_mps2 if speeding_up else p.wheel_decel_mps2
    delta = rate * dt
    nxt = min(target, current + delta) if target > current else max(target, current - delta)
    # Braking through zero ends at zero for this step; the next step accelerates the other way.
    if current * nxt < 0.0:
        return 0.0
    return nxt


def step(
    state: VehicleState,
    command: tuple[float, float],
    dt: float,
    params: VehicleParams,
    yaw_slip: float = 0.0,
) -> VehicleState:
    """Advance the vehicle by dt seconds under a true-unit (v m/s, ω rad/s) command."""
    tl, tr = wheel_targets(command[0], command[1], params)
    vl = _approach(state.v_left_mps, tl, dt, params)
    vr = _approach(state.v_right_mps, tr, dt, params)
    c = params.half_track_m
    # Midpoint integration of the pose over the step (speeds change linearly within it).
    v0 = (state.v_left_mps + state.v_right_mps) * 0.5
    v1 = (vl + vr) * 0.5
    w0 = (state.v_right_mps - state.v_left_mps) / (2.0 * c) * (1.0 - yaw_slip)
    w1 = (vr - vl) / (2.0 * c) * (1.0 - yaw_slip)
    v = (v0 + v1) * 0.5
    w = (w0 + w1) * 0.5
    h_mid = state.heading_rad + w * dt * 0.5
    x = state.x_m + v * math.cos(h_mid) * dt
    y = state.y_m + v * math.sin(h_mid) * dt
    h = state.heading_rad + w * dt
    if h > math.pi:
        h -= 2.0 * math.pi
    elif h <= -math.pi:
        h += 2.0 * math.pi
    return VehicleState(x, y, h, vl, vr)
