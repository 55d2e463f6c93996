"""Baseline `stanley`: the Stanley steering law (Hoffmann, Tomlin, Montemerlo, Thrun, ACC 2007).

δ = ψ_e + atan(k·e / (k_soft + v)), e the cross-track error of the front axle, ψ_e the heading
error to the segment, δ clipped to ±δ_max. A skid-steer has no steered axle, so the law drives a
virtual bicycle of wheelbase L: ω = v·tan(δ)/L. Speed: the worksheets' distance controller (5.2);
the planner changes segment at 5.4's distance. Tuning: docs/precision.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from altar.control.p_control import HelmsmanGains, distance_controller
from altar.estimation.measurements import Estimate
from altar.geo import wrap_angle
from altar.guidance.base import STOP, Command, Diagnostics, RouteView
from altar.guidance.carrot import finished, segment_state


@dataclass(frozen=True, slots=True)
class StanleyParams:
    #: Cross-track gain (1/s) and softening speed (m/s). Published k = 2.5; the sweep of
    #: bench/sweep_baselines.py chose 5 (k ∈ {0.5, 1, 2.5, 5}, δ_max ∈ {30°, 45°, 60°}).
    k_per_s: float = 5.0
    k_soft_mps: float = 1.0
    #: Virtual wheelbase (m): the RobuROC4's axle spacing, about half its 1.38 m length.
    wheelbase_m: float = 0.69
    max_steer_rad: float = math.radians(45.0)
    gains: HelmsmanGains = field(default_factory=HelmsmanGains)
    stop_tolerance_m: float = 0.01

    def __post_init__(self) -> None:
        if not (self.k_per_s > 0 and self.k_soft_mps >= 0 and self.wheelbase_m > 0):
            raise ValueError("StanleyParams: k > 0, k_soft ≥ 0 and wheelbase > 0 needed")
        if not 0 < self.max_steer_rad < math.pi / 2:
            raise ValueError(f"StanleyParams.max_steer_rad {self.max_steer_rad!r} not in (0, π/2)")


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
        v = distance_controller(state.distance_m, p.gains, route.speed_scale)
        w_cap = route.speed_scale * p.gains.max_angular_radps
        omega = max(v_now, 0.3) * math.tan(delta) / p.wheelbase_m
        omega = max(-w_cap, min(w_cap, omega))
        diag = Diagnostics(state.cross_track_m, state.distance_m, delta)
        advance = not seg.is_last and state.remaining_m <= seg.change_distance_m
        return Command(v, omega, diag, advance=advance)
