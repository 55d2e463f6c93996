"""The two P controllers of worksheet 5.2, saturated at a fraction of the measured maxima."""

from __future__ import annotations

from dataclasses import dataclass

from altar.vehicle.params import ROBUROC4, VehicleParams


@dataclass(frozen=True, slots=True)
class HelmsmanGains:
    """Gains and saturations of 5.2 (true units); the saturations are the vehicle's."""

    #: Distance gain (1/s). 5.2 derives K_v ≤ 2.11 from the deceleration and chooses 1.
    k_v: float = 1.0
    #: Heading-error gain (1/s). 5.2 derives K_ω ≤ 2.87 and chooses 2.
    k_omega: float = 2.0
    #: Maximum linear speed, table 4.2 (m/s).
    max_linear_mps: float = ROBUROC4.max_wheel_speed_mps
    #: Maximum yaw rate, table 4.2 (rad/s).
    max_angular_radps: float = ROBUROC4.measured_max_yaw_rate_radps

    def __post_init__(self) -> None:
        for name in ("k_v", "k_omega", "max_linear_mps", "max_angular_radps"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"HelmsmanGains.{name} must be > 0, got {getattr(self, name)!r}")

    @classmethod
    def for_vehicle(cls, vehicle: VehicleParams) -> HelmsmanGains:
        """5.2's gains, saturated at this vehicle's measured top speed and yaw rate."""
        return cls(
            max_linear_mps=vehicle.max_wheel_speed_mps,
            max_angular_radps=vehicle.measured_max_yaw_rate_radps,
        )


def _clip(value: float, limit: float) -> float:
    return max(-limit, min(limit, value))


def distance_controller(distance_m: float, gains: HelmsmanGains, speed_scale: float) -> float:
    """v = K_v · d, saturated at speed_scale × the maximum linear speed (m/s)."""
    return _clip(gains.k_v * distance_m, speed_scale * gains.max_linear_mps)


def angle_controller(error_rad: float, gains: HelmsmanGains, speed_scale: float) -> float:
    """ω = K_ω · θ_e, saturated at speed_scale × the maximum yaw rate (rad/s)."""
    return _clip(gains.k_omega * error_rad, speed_scale * gains.max_angular_radps)
