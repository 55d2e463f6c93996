"""The two P controllers of worksheet 5.2, saturated at a fraction of the measured maxima."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class HelmsmanGains:
    """Gains and saturations of 5.2 (true units)."""

    #: Distance gain (1/s). 5.2 derives K_v ≤ 2.11 from the deceleration and chooses 1.
    k_v: float = 1.0
    #: Heading-error gain (1/s). 5.2 derives K_ω ≤ 2.87 and chooses 2.
    k_omega: float = 2.0
    #: Maximum linear speed, table 4.2 (m/s).
    max_linear_mps: float = 2.59
    #: Maximum yaw rate, table 4.2 (rad/s).
    max_angular_radps: float = 3.51

    def __post_init__(self) -> None:
        for name in ("k_v", "k_omega", "max_linear_mps", "max_angular_radps"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"HelmsmanGains.{name} must be > 0, got {getattr(self, name)!r}")


def _clip(value: float, limit: float) -> float:
    return max(-limit, min(limit, value))


def distance_controller(distance_m: float, gains: HelmsmanGains, speed_scale: float) -> float:
    """v = K_v · d, saturated at speed_scale × the maximum linear speed (m/s)."""
    return _clip(gains.k_v * distance_m, speed_scale * gains.max_linear_mps)


def angle_controller(error_rad: float, gains: HelmsmanGains, speed_scale: float) -> float:
    """ω = K_ω · θ_e, saturated at speed_scale × the maximum yaw rate (rad/s)."""
    return _clip(gains.k_omega * error_rad, speed_scale * gains.max_angular_radps)
