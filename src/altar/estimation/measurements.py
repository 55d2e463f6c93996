"""Measurements the onboard chain receives (local frame, SI units, true speeds)."""

from __future__ import annotations

import math
from dataclasses import dataclass

#: Position modes (the protocol's Pose status uses the same numbers).
MODE_AUTONOMOUS = 0
MODE_DIFFERENTIAL = 1
MODE_RTK_FLOAT = 2
MODE_RTK_FIXED = 3
MODE_NO_FIX = 255


@dataclass(frozen=True, slots=True)
class PositionMeasurement:
    """A GPS fix of the antenna: time of the fix (s), position (m), ground speed and course."""

    t_s: float
    x_m: float
    y_m: float
    speed_mps: float
    course_rad: float  # CCW from east
    position_mode: int = MODE_RTK_FIXED
    satellites: int = 0


@dataclass(frozen=True, slots=True)
class HeadingMeasurement:
    """A compass heading, already calibrated and offset-corrected (rad CCW from east)."""

    t_s: float
    heading_rad: float


@dataclass(frozen=True, slots=True)
class OdometryMeasurement:
    """Wheel-pair speeds from the base, converted to true units with the configured factor."""

    t_s: float
    v_left_mps: float
    v_right_mps: float


@dataclass(frozen=True, slots=True)
class Estimate:
    """The pose the controller steers by: the point it controls (m), heading, speeds, health."""

    t_s: float
    x_m: float
    y_m: float
    heading_rad: float
    v_mps: float
    omega_radps: float
    #: Seconds since the last usable position / heading (inf when none yet).
    position_age_s: float
    heading_age_s: float
    position_mode: int = MODE_NO_FIX
    satellites: int = 0
    #: Seconds since the last compass heading the estimator accepted (rejected spikes and
    #: silence both count); None where it is the same as heading_age_s. The 0x05 failsafe
    #: reads it: the contract stops the robot when the compass is silent or rejected.
    compass_age_s: float | None = None

    #: What the estimator learnt (fields, so a controller reads them whatever the estimator):
    #: true yaw rate ÷ odometry yaw rate (1 − skid) and its 1-sigma spread (an estimator that
    #: learns nothing leaves 1.0 ± 0: the configured model is taken as it is);
    yaw_rate_scale: float = 1.0
    yaw_rate_scale_sigma: float = 0.0
    #: true speed ÷ odometry speed;
    speed_scale: float = 1.0
    #: the antenna lever arm in use (vehicle frame, x forward, y left) (m) and whether it is
    #: learnt (else: the configured one);
    antenna_m: tuple[float, float] = (0.0, 0.0)
    lever_arm_learnt: bool = False
    #: the latency of the last accepted fix as estimated (s; NaN = unknown). The fusion filter
    #: reports the GPS's fixed latency (the part of offset + latency the arrivals cannot show);
    #: the chain places fixes with it and adds each fix's own jitter for Diagnostics.
    gps_latency_s: float = math.nan
    #: The configured setting the estimator's evidence says is wrong: 0 none, 1 antenna
    #: position, 2 wheel factor, 3 clock/latency, 4 compass calibration (Diagnostics `suspect`).
    config_suspect: int = 0

    @property
    def compass_or_heading_age_s(self) -> float:
        return self.heading_age_s if self.compass_age_s is None else self.compass_age_s

    @property
    def has_position(self) -> bool:
        return self.position_age_s < float("inf")
