"""Skid-steer kinematics of worksheet 4.1 and the wheel saturation rule of 4.3."""

from __future__ import annotations


def wheel_speeds(v_mps: float, omega_radps: float, half_track_m: float) -> tuple[float, float]:
    """(v_L, v_R) from forward speed and yaw rate: eq. 4.7 and 4.8."""
    d = omega_radps * half_track_m
    return v_mps - d, v_mps + d


def body_speeds(v_left_mps: float, v_right_mps: float, half_track_m: float) -> tuple[float, float]:
    """(v_fwd, ω) from the wheel-pair speeds: eq. 4.9 and 4.10."""
    return (v_right_mps + v_left_mps) / 2.0, (v_right_mps - v_left_mps) / (2.0 * half_track_m)


def saturate_wheels(
    v_left_mps: float, v_right_mps: float, max_wheel_speed_mps: float
) -> tuple[float, float]:
    """The rule of 4.3: a wheel pair beyond the limit is clipped, the other left unchanged."""
    m = max_wheel_speed_mps
    return max(-m, min(m, v_left_mps)), max(-m, min(m, v_right_mps))
