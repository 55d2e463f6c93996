"""RobuROC4 parameters (worksheet 4, table 2.1), each tagged with its units.

"True" figures are what the ground sees; "base" figures are the robuBOX's own units, which
undercount by the wheel factor (the robot was ordered with larger wheels, 4.2): true = base × 1.3.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class VehicleParams:
    """One parameters object for the vehicle model and everything that limits commands."""

    #: Half the distance between the wheel pairs' contact lines, c of eq. 4.5–4.10 (m).
    half_track_m: float = 0.34
    #: Largest wheel-pair speed, either direction, true units (4.2, table 4.2) (m/s).
    max_wheel_speed_mps: float = 2.59
    #: Wheel-pair acceleration and deceleration, true units (the 4.4 model) (m/s²).
    wheel_accel_mps2: float = 2.12
    wheel_decel_mps2: float = 2.73
    #: The base's command limits as it reports them, in base units (4.2): 2 m/s and 5 rad/s.
    base_max_linear_mps: float = 2.0
    base_max_angular_radps: float = 5.0
    #: true speed = base-reported speed × wheel_factor (4.2).
    wheel_factor: float = 1.3
    #: Outcomes measured in 4.2 (table 4.2), used by the controller design of 5.2 — not extra
    #: clips in the model.
    measured_max_yaw_rate_radps: float = 3.51
    measured_yaw_accel_radps2: float = 2.01
    measured_yaw_decel_radps2: float = 5.04
    #: Table 2.1 dimensions (m).
    length_m: float = 1.380
    height_m: float = 0.830
    width_m: float = 0.812
    track_width_m: float = 0.685
    tire_width_m: float = 0.105

    def __post_init__(self) -> None:
        for name in (
            "half_track_m",
            "max_wheel_speed_mps",
            "wheel_accel_mps2",
            "wheel_decel_mps2",
            "base_max_linear_mps",
            "base_max_angular_radps",
            "wheel_factor",
        ):
            value = getattr(self, name)
            if not (value > 0.0 and value < float("inf")):
                raise ValueError(f"VehicleParams.{name} must be positive and finite, got {value!r}")

    @property
    def max_linear_input_mps(self) -> float:
        """The base's linear command limit in true units (2 m/s × 1.3 = 2.6 m/s)."""
        return self.base_max_linear_mps * self.wheel_factor

    @property
    def max_angular_input_radps(self) -> float:
        """The base's angular command limit in true units (5 rad/s × 1.3 = 6.5 rad/s)."""
        return self.base_max_angular_radps * self.wheel_factor


ROBUROC4 = VehicleParams()
