"""Baseline `pure_pursuit`: Coulter's pure pursuit (CMU-RI-TR-92-01) with a speed-scaled look-ahead.

Curvature to the look-ahead point: κ = 2·y / L², y its lateral offset in the vehicle frame and
L = clamp(t_la · v, L_min, L_max) the look-ahead distance; ω = v·κ. Speed: the worksheets'
distance controller (5.2, v = K_v·d to the segment's end) so it slows for corners and stops; the
planner changes segment at 5.4's distance. Tuning: docs/precision.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from altar.control.p_control import HelmsmanGains, distance_controller
from altar.estimation.measurements import Estimate
from altar.guidance.base import STOP, Command, Diagnostics, RouteView
from altar.guidance.carrot import finished, pursue, segment_state


@dataclass(frozen=True, slots=True)
class PurePursuitParams:
    #: Look-ahead time (s) and bounds (m). Start: Nav2's 1.5 s, 0.3–0.9 m at 0.5 m/s scaled to
    #: 2.59 m/s (max 4.7 m); bench/sweep_baselines.py chose t = 0.5 s, L_min = 0.6 m.
    lookahead_time_s: float = 0.5
    min_lookahead_m: float = 0.6
    max_lookahead_m: float = 4.7
    gains: HelmsmanGains = field(default_factory=HelmsmanGains)
    stop_tolerance_m: float = 0.01

    def __post_init__(self) -> None:
        if not (0 < self.min_lookahead_m <= self.max_lookahead_m and self.lookahead_time_s > 0):
            raise ValueError("PurePursuitParams: need 0 < min ≤ max look-ahead and time > 0")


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
        v = distance_controller(state.distance_m, p.gains, route.speed_scale)
        w_cap = route.speed_scale * p.gains.max_angular_radps
        omega = max(-w_cap, min(w_cap, max(v_now, 0.3) * pp.curvature_per_m))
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
