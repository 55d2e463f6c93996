"""The worksheets' "good helmsman" guidance (5.1) with the P controllers of 5.2.

Exactly the published law: project the position on the segment, aim d_a ahead of the projection
(‖P_end − P‖/c_h within l of the end, k beyond), steer the heading error with K_ω, drive the
distance to the end with K_v. The segment changes at 5.4's distance; at the last waypoint the
stopping rule below ends the route.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from altar.estimation.measurements import Estimate
from altar.geo import wrap_angle
from altar.guidance.base import STOP, Command, Diagnostics, RouteView
from altar.guidance.p_control import HelmsmanGains, angle_controller, distance_controller
from altar.vehicle.params import VehicleParams


@dataclass(frozen=True, slots=True)
class HelmsmanParams:
    """5.1's aiming figures (m) and 5.2's gains."""

    #: Constant aim distance beyond l (m).
    k_m: float = 2.0
    #: Within l of the end the aim distance is ‖P_end − P‖ / c_h.
    c_h: float = 2.0
    #: Threshold l = c_h · k (eq. 5.3) keeps d_a continuous (m).
    l_m: float = 4.0
    gains: HelmsmanGains = field(default_factory=HelmsmanGains)
    #: Stopping rule at the last waypoint: stop once the along-track distance left is at most
    #: this (m). v = K_v·d makes the approach exponential, so the rule ends it; with the
    #: RobuROC4's deceleration the vehicle then stops within a millimetre, far inside r.2's 55 mm.
    stop_tolerance_m: float = 0.01

    def __post_init__(self) -> None:
        if not (self.k_m > 0 and self.c_h > 0 and self.l_m > 0 and self.stop_tolerance_m > 0):
            raise ValueError("HelmsmanParams: k_m, c_h, l_m and stop_tolerance_m must be > 0")

    @classmethod
    def for_vehicle(cls, vehicle: VehicleParams) -> HelmsmanParams:
        """5.1's aiming figures with 5.2's controllers saturated at this vehicle's maxima."""
        return cls(gains=HelmsmanGains.for_vehicle(vehicle))


def aim_distance(dist_to_end_m: float, p: HelmsmanParams) -> float:
    """d_a of eq. 5.2."""
    return dist_to_end_m / p.c_h if dist_to_end_m <= p.l_m else p.k_m


@dataclass(frozen=True, slots=True)
class HelmsmanGeometry:
    projection: tuple[float, float]
    aim: tuple[float, float]
    reference_rad: float
    error_rad: float
    distance_m: float
    along_remaining_m: float
    cross_track_m: float


def helmsman_geometry(
    start: tuple[float, float],
    end: tuple[float, float],
    position: tuple[float, float],
    heading_rad: float,
    p: HelmsmanParams,
) -> HelmsmanGeometry:
    """Projection, aiming point, reference angle and heading error of 5.1."""
    ax, ay = start
    bx, by = end
    px, py = position
    tx, ty = bx - ax, by - ay
    length = math.hypot(tx, ty)
    ux, uy = tx / length, ty / length
    s = (px - ax) * ux + (py - ay) * uy
    qx, qy = ax + s * ux, ay + s * uy
    d_a = aim_distance(math.hypot(bx - qx, by - qy), p)
    aim = (qx + d_a * ux, qy + d_a * uy)
    reference = math.atan2(aim[1] - py, aim[0] - px)
    return HelmsmanGeometry(
        projection=(qx, qy),
        aim=aim,
        reference_rad=reference,
        error_rad=wrap_angle(reference - heading_rad),
        distance_m=math.hypot(bx - px, by - py),
        along_remaining_m=length - s,
        cross_track_m=ux * (py - ay) - uy * (px - ax),
    )


class Helmsman:
    """The worksheets' controller, registered as `helmsman`."""

    name = "helmsman"

    def __init__(self, params: HelmsmanParams | None = None) -> None:
        self.params = params if params is not None else HelmsmanParams()

    def reset(self) -> None:
        """Stateless: nothing to reset."""

    def step(self, t_s: float, estimate: Estimate, route: RouteView) -> Command:
        seg = route.segment
        if seg is None:
            return STOP
        g = helmsman_geometry(
            seg.start, seg.end, (estimate.x_m, estimate.y_m), estimate.heading_rad, self.params
        )
        diag = Diagnostics(g.cross_track_m, g.distance_m, g.error_rad, g.aim[0], g.aim[1])
        if seg.is_last and g.along_remaining_m <= self.params.stop_tolerance_m:
            return Command(0.0, 0.0, diag, finished=True)
        gains = self.params.gains
        return Command(
            distance_controller(g.distance_m, gains, route.speed_scale),
            angle_controller(g.error_rad, gains, route.speed_scale),
            diag,
            advance=not seg.is_last and g.along_remaining_m <= seg.change_distance_m,
        )
