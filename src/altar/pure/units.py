"""Between true units (what the ground sees) and the base's own (true = base × wheel factor).

Worksheet 4.2: the ASETA RobuROC4 has larger wheels than its controller assumes, so every speed
it reports, and its odometry, under-reads by the wheel factor (1.3); commands are scaled down by
the same factor. Only the vehicle-base driver and emulator see base units.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from altar.pure.commands import DifferentialCommand
from altar.pure.replies import DifferentialPropertiesReply
from altar.pure.wire import check_f64


def _check_factor(wheel_factor: float) -> None:
    if not (math.isfinite(wheel_factor) and wheel_factor > 0.0):
        raise ValueError(f"wheel_factor must be positive and finite, got {wheel_factor!r}")


@dataclass(frozen=True, slots=True)
class CommandLimits:
    """The base's command limits (its MinLS..MaxLS, MinAS..MaxAS), in BASE units (m/s, rad/s)."""

    min_linear_mps: float = -2.0
    max_linear_mps: float = 2.0
    min_angular_radps: float = -5.0
    max_angular_radps: float = 5.0

    def __post_init__(self) -> None:
        for name in ("min_linear_mps", "max_linear_mps", "min_angular_radps", "max_angular_radps"):
            check_f64("CommandLimits", name, getattr(self, name))
        if not self.min_linear_mps <= 0.0 <= self.max_linear_mps:
            raise ValueError(
                f"CommandLimits: linear range {self.min_linear_mps}..{self.max_linear_mps} m/s "
                "must contain 0"
            )
        if not self.min_angular_radps <= 0.0 <= self.max_angular_radps:
            raise ValueError(
                f"CommandLimits: angular range {self.min_angular_radps}..{self.max_angular_radps}"
                " rad/s must contain 0"
            )

    @classmethod
    def from_properties(cls, p: DifferentialPropertiesReply) -> CommandLimits:
        """The limits in a base's Differential properties (ValueError if they are absurd)."""
        return cls(p.min_linear_mps, p.max_linear_mps, p.min_angular_radps, p.max_angular_radps)

    def clamp(self, linear_mps: float, angular_radps: float) -> tuple[float, float]:
        """Clip a base-unit command into the limits, each axis on its own."""
        v = min(self.max_linear_mps, max(self.min_linear_mps, linear_mps))
        w = min(self.max_angular_radps, max(self.min_angular_radps, angular_radps))
        return v, w


def command_from_true(
    v_mps: float, omega_radps: float, wheel_factor: float, limits: CommandLimits
) -> DifferentialCommand:
    """The Differential command for a true-unit (v, ω): ÷ wheel factor, then clamped."""
    _check_factor(wheel_factor)
    if not (math.isfinite(v_mps) and math.isfinite(omega_radps)):
        raise ValueError(f"command must be finite, got v={v_mps!r} m/s, ω={omega_radps!r} rad/s")
    v, w = limits.clamp(v_mps / wheel_factor, omega_radps / wheel_factor)
    return DifferentialCommand(v, w)


def to_true(base_value: float, wheel_factor: float) -> float:
    """A base-unit speed or distance in true units."""
    return base_value * wheel_factor


def to_base(true_value: float, wheel_factor: float) -> float:
    """A true-unit speed or distance in base units."""
    return true_value / wheel_factor


@dataclass(frozen=True, slots=True)
class OdometryPose:
    """A planar pose in the odometry frame: x, y (m), heading (rad CCW, wrapped to (−π, π])."""

    x_m: float
    y_m: float
    heading_rad: float


def _wrap(a: float) -> float:
    a = math.fmod(a + math.pi, 2.0 * math.pi)
    if a <= 0.0:
        a += 2.0 * math.pi
    return a - math.pi


def rescale_odometry(
    true_pose: OdometryPose, prev_base: OdometryPose, new_base: OdometryPose, wheel_factor: float
) -> OdometryPose:
    """Advance a true-unit odometry pose by one base odometry increment.

    The base integrates its under-read wheel speeds, so both its distances and its heading
    changes are 1/wheel_factor of the truth (worksheet 4.3, eq. 4.9–4.10 with k). The increment
    is split into forward/lateral parts in the base's own mid-step heading, scaled by the factor,
    and applied at the true mid-step heading: exact for arcs of constant curvature.
    """
    _check_factor(wheel_factor)
    k = wheel_factor
    dth_b = _wrap(new_base.heading_rad - prev_base.heading_rad)
    mid_b = prev_base.heading_rad + dth_b / 2.0
    dx, dy = new_base.x_m - prev_base.x_m, new_base.y_m - prev_base.y_m
    fwd = dx * math.cos(mid_b) + dy * math.sin(mid_b)
    lat = -dx * math.sin(mid_b) + dy * math.cos(mid_b)
    mid_t = true_pose.heading_rad + k * dth_b / 2.0
    c, s = math.cos(mid_t), math.sin(mid_t)
    return OdometryPose(
        true_pose.x_m + k * (fwd * c - lat * s),
        true_pose.y_m + k * (fwd * s + lat * c),
        _wrap(true_pose.heading_rad + k * dth_b),
    )
