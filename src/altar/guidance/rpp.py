"""Baseline `rpp`: Nav2's regulated pure pursuit (Macenski et al., 2023), its regulation rules.

Pure pursuit with a velocity-scaled look-ahead L = clamp(t_la · v, L_min, L_max), curvature
κ = 2·y/L², ω = v·κ; the linear speed is regulated as nav2_regulated_pure_pursuit_controller's
regulation_functions.hpp defines it: by curvature (below a minimum radius the speed scales with
the radius, floored at a minimum speed) and on approach to the goal (scaled by the remaining
distance, floored at the minimum approach speed). Rotate-to-heading is off (r.3 forbids turning
on the spot); the cost rule needs a costmap and is left out. Tuning: docs/precision.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from altar.estimation.measurements import Estimate
from altar.guidance.base import STOP, Command, Diagnostics, RouteView
from altar.guidance.carrot import closer_to_next, finished, nav2_scaled, pursue, segment_state
from altar.vehicle.params import ROBUROC4, VehicleParams


@dataclass(frozen=True, slots=True)
class RppParams:
    """Nav2's parameter names; figures scaled from its 0.5 m/s defaults to this vehicle."""

    desired_linear_vel: float = ROBUROC4.max_wheel_speed_mps
    #: Nav2: 1.5 s, 0.3–0.9 m (for 0.5 m/s); the sweep of bench/sweep_baselines.py chose 0.5 s
    #: and 1.5 m to Nav2's 0.9 m scaled to the top speed (≈ 4.7 m).
    lookahead_time: float = 0.5
    min_lookahead_dist: float = 1.5
    max_lookahead_dist: float = nav2_scaled(0.9, ROBUROC4.max_wheel_speed_mps)
    regulated_linear_scaling_min_radius: float = 0.9
    regulated_linear_scaling_min_speed: float = 0.25
    #: Nav2's 0.6 m suits 0.5 m/s; scaled to the top speed so the approach can brake from it.
    approach_velocity_scaling_dist: float = nav2_scaled(0.6, ROBUROC4.max_wheel_speed_mps)
    min_approach_linear_velocity: float = 0.05
    max_angular_vel: float = ROBUROC4.measured_max_yaw_rate_radps
    #: Goal tolerance (m): r.2's scale, not Nav2's 0.25 m.
    xy_goal_tolerance: float = 0.01

    def __post_init__(self) -> None:
        if not (0 < self.min_lookahead_dist <= self.max_lookahead_dist):
            raise ValueError("RppParams: need 0 < min_lookahead_dist ≤ max_lookahead_dist")
        if not (self.desired_linear_vel > 0 and self.min_approach_linear_velocity > 0.01):
            raise ValueError("RppParams: desired_linear_vel > 0, min approach speed > 0.01")

    @classmethod
    def for_vehicle(cls, vehicle: VehicleParams) -> RppParams:
        """The chosen tuning on this vehicle: its top speed and yaw rate."""
        return cls(
            desired_linear_vel=vehicle.max_wheel_speed_mps,
            # Never below the chosen minimum, however slow the vehicle.
            max_lookahead_dist=max(
                cls().min_lookahead_dist, nav2_scaled(0.9, vehicle.max_wheel_speed_mps)
            ),
            approach_velocity_scaling_dist=nav2_scaled(0.6, vehicle.max_wheel_speed_mps),
            max_angular_vel=vehicle.measured_max_yaw_rate_radps,
        )


def curvature_constraint(raw_linear_vel: float, curvature: float, min_radius: float) -> float:
    """Nav2 heuristics::curvatureConstraint."""
    radius = abs(1.0 / curvature) if curvature != 0.0 else math.inf
    if radius < min_radius:
        return raw_linear_vel * (1.0 - abs(radius - min_radius) / min_radius)
    return raw_linear_vel


def approach_velocity_constraint(
    constrained_linear_vel: float, remaining_m: float, min_approach: float, scaling_dist: float
) -> float:
    """Nav2 heuristics::approachVelocityConstraint (remaining distance to the goal)."""
    scale = remaining_m / scaling_dist if remaining_m < scaling_dist else 1.0
    approach = max(constrained_linear_vel * scale, min_approach)
    return min(constrained_linear_vel, approach)


class RegulatedPurePursuit:
    name = "rpp"

    def __init__(self, params: RppParams | None = None) -> None:
        self.params = params if params is not None else RppParams()

    def reset(self) -> None:
        """Stateless."""

    def step(self, t_s: float, estimate: Estimate, route: RouteView) -> Command:
        state = segment_state(route, estimate)
        if state is None:
            return STOP
        p = self.params
        done = finished(state, p.xy_goal_tolerance)
        if done is not None:
            return done
        v_now = max(0.0, estimate.v_mps)
        pp = pursue(
            route,
            state,
            estimate.heading_rad,
            v_now,
            p.lookahead_time,
            p.min_lookahead_dist,
            p.max_lookahead_dist,
        )
        kappa = pp.curvature_per_m
        v_des = p.desired_linear_vel * route.speed_scale
        v = curvature_constraint(v_des, kappa, p.regulated_linear_scaling_min_radius)
        v = max(v, min(p.regulated_linear_scaling_min_speed, v_des))
        seg = state.segment
        if seg.is_last:
            v = approach_velocity_constraint(
                v,
                state.remaining_m,
                p.min_approach_linear_velocity,
                p.approach_velocity_scaling_dist,
            )
        w_cap = route.speed_scale * p.max_angular_vel
        omega = max(-w_cap, min(w_cap, v * kappa))
        diag = Diagnostics(
            state.cross_track_m,
            state.distance_m,
            math.atan2(pp.left_m, pp.forward_m),
            pp.aim[0],
            pp.aim[1],
        )
        window = max(pp.lookahead_m, seg.change_distance_m)
        return Command(v, omega, diag, advance=closer_to_next(route, state.position, window))
