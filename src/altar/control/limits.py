"""The velocity limiters of worksheet 5.3, applied to every controller's output.

Linear limiter: v ≤ v_wheel_max − |ω|·c (decoupling: keep the yaw rate, shed speed), but never
below half of v_wheel_max, where the most yaw headroom is (figure 5.5).
Angular limiter: |ω| ≤ (|v| − v_min)/c, never negative, so the slower wheel pair keeps at least
v_min forwards and the pairs never turn opposite (r.3).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from altar.vehicle.params import ROBUROC4, VehicleParams


@dataclass(frozen=True, slots=True)
class LimiterParams:
    """Limiter figures (true units); wheel speed and half track are the vehicle's."""

    max_wheel_speed_mps: float = ROBUROC4.max_wheel_speed_mps
    half_track_m: float = ROBUROC4.half_track_m
    #: Least speed the slower wheel pair keeps (5.3) (m/s).
    min_wheel_speed_mps: float = 0.2
    #: The linear limiter never goes below this fraction of max_wheel_speed_mps (figure 5.5).
    linear_floor_fraction: float = 0.5

    def __post_init__(self) -> None:
        if not (self.max_wheel_speed_mps > 0 and self.half_track_m > 0):
            raise ValueError("LimiterParams: wheel speed and half track must be > 0")
        if not 0.0 <= self.min_wheel_speed_mps < self.max_wheel_speed_mps:
            raise ValueError(
                f"LimiterParams.min_wheel_speed_mps {self.min_wheel_speed_mps!r} must be in "
                f"[0, max_wheel_speed_mps)"
            )
        if not 0.0 <= self.linear_floor_fraction <= 1.0:
            raise ValueError(
                f"LimiterParams.linear_floor_fraction {self.linear_floor_fraction!r} not in [0, 1]"
            )

    @classmethod
    def for_vehicle(cls, vehicle: VehicleParams) -> LimiterParams:
        """5.3's limiters for this vehicle's wheel speed and half track (5.3's own margins)."""
        return cls(
            max_wheel_speed_mps=vehicle.max_wheel_speed_mps, half_track_m=vehicle.half_track_m
        )


def linear_velocity_limit(v_mps: float, omega_radps: float, p: LimiterParams) -> float:
    """The linear limiter: |v| ≤ max(v_max − |ω|c, v_max/2), sign kept."""
    limit = max(
        p.max_wheel_speed_mps - abs(omega_radps) * p.half_track_m,
        p.max_wheel_speed_mps * p.linear_floor_fraction,
    )
    return math.copysign(min(abs(v_mps), limit), v_mps)


def angular_velocity_limit(v_mps: float, omega_radps: float, p: LimiterParams) -> float:
    """The angular limiter: |ω| ≤ max(0, (|v| − v_min)/c), sign kept."""
    limit = max(0.0, (abs(v_mps) - p.min_wheel_speed_mps) / p.half_track_m)
    return math.copysign(min(abs(omega_radps), limit), omega_radps)


def limit_command(v_mps: float, omega_radps: float, p: LimiterParams) -> tuple[float, float]:
    """Both limiters in the order of figure 5.1: linear first, then angular."""
    v = linear_velocity_limit(v_mps, omega_radps, p)
    return v, angular_velocity_limit(v, omega_radps, p)
