"""Worksheet 5.2–5.3: the gain derivations, the limiters (figures 5.5, 5.6) and r.3."""

from __future__ import annotations

import dataclasses

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from altar.control import (
    LimiterParams,
    angular_velocity_limit,
    limit_command,
    linear_velocity_limit,
)
from altar.guidance.p_control import HelmsmanGains, angle_controller, distance_controller
from altar.vehicle import ROBUROC4, VehicleParams, VehicleState, step, wheel_speeds

P = LimiterParams()


def _braking(v0: float, a: float) -> tuple[float, float]:
    """Time and distance to stop from v0 at constant deceleration a (eq. 5.4)."""
    t = v0 / a
    return t, v0 * t - 0.5 * a * t * t


def test_distance_gain_derivation():
    t, d = _braking(ROBUROC4.max_wheel_speed_mps, ROBUROC4.wheel_decel_mps2)
    assert t == pytest.approx(0.95, abs=0.005)
    assert d == pytest.approx(1.23, abs=0.005)
    assert ROBUROC4.max_wheel_speed_mps / d == pytest.approx(2.11, abs=0.01)
    assert HelmsmanGains().k_v == 1.0  # the margin 5.2 chooses


def test_angle_gain_derivation():
    # 5.2 rounds the stopping time to 0.7 s before computing the angle.
    t = round(ROBUROC4.measured_max_yaw_rate_radps / ROBUROC4.measured_yaw_decel_radps2, 1)
    theta = 3.51 * t - 0.5 * 5.04 * t * t
    assert t == 0.7 and theta == pytest.approx(1.22, abs=0.005)
    assert 3.51 / theta == pytest.approx(2.87, abs=0.01)
    g = HelmsmanGains()
    assert g.k_omega == 2.0
    assert g.max_angular_radps / g.k_omega == pytest.approx(1.76, abs=0.01)  # 1.755


def test_p_controllers_saturate_at_the_speed_scale():
    g = HelmsmanGains()
    assert distance_controller(1.0, g, 1.0) == 1.0
    assert distance_controller(10.0, g, 1.0) == 2.59
    assert distance_controller(10.0, g, 0.5) == pytest.approx(1.295)
    assert angle_controller(0.5, g, 1.0) == 1.0
    assert angle_controller(-3.0, g, 1.0) == -3.51
    assert angle_controller(3.0, g, 0.5) == pytest.approx(1.755)


def test_figure_5_5_linear_limiter():
    # Constant 2.59 m/s in, ω increasing: v falls as 2.59 − |ω|c until it floors at 2.59/2.
    assert linear_velocity_limit(2.59, 0.0, P) == 2.59
    assert linear_velocity_limit(2.59, 1.0, P) == pytest.approx(2.25)
    assert linear_velocity_limit(2.59, -2.0, P) == pytest.approx(1.91)
    assert linear_velocity_limit(2.59, 3.51, P) == pytest.approx(2.59 - 3.51 * 0.34)
    assert linear_velocity_limit(2.59, 5.0, P) == pytest.approx(1.295)  # the floor
    assert linear_velocity_limit(1.0, 3.51, P) == 1.0  # below the limit: untouched


def test_figure_5_6_angular_limiter():
    assert angular_velocity_limit(0.5, 3.0, P) == pytest.approx(0.88, abs=0.005)
    assert angular_velocity_limit(1.0, 3.0, P) == pytest.approx(2.35, abs=0.005)
    assert angular_velocity_limit(1.0, -3.0, P) == pytest.approx(-2.35, abs=0.005)
    assert angular_velocity_limit(0.15, 1.0, P) == 0.0  # never negative
    assert angular_velocity_limit(1.0, 0.5, P) == 0.5


@settings(max_examples=500, deadline=None)
@given(st.floats(0.0, 3.0), st.floats(-8.0, 8.0))
def test_limited_commands_never_turn_a_wheel_pair_backwards(v, w):
    lv, lw = limit_command(v, w, P)
    vl, vr = wheel_speeds(lv, lw, P.half_track_m)
    assert vl >= -1e-12 and vr >= -1e-12
    assert max(vl, vr) <= P.max_wheel_speed_mps + 1e-9 or lw == 0.0
    if lv >= P.min_wheel_speed_mps:
        assert min(vl, vr) >= P.min_wheel_speed_mps - 1e-9


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.tuples(st.floats(0.0, 3.0), st.floats(-8.0, 8.0)), min_size=1, max_size=12),
    st.floats(0.0, 2.59),
)
def test_limited_commands_through_the_dynamics_never_reverse(commands, v0):
    s = VehicleState(v_left_mps=v0, v_right_mps=v0)
    for v, w in commands:
        cmd = limit_command(v, w, P)
        for _ in range(20):
            s = step(s, cmd, 0.01, ROBUROC4)
            assert s.v_left_mps >= 0.0 and s.v_right_mps >= 0.0


def test_limiter_parameters_validate():
    with pytest.raises(ValueError, match="min_wheel_speed_mps"):
        LimiterParams(min_wheel_speed_mps=3.0)


@settings(max_examples=300, deadline=None)
@given(
    st.builds(
        VehicleParams,
        half_track_m=st.floats(0.2, 0.8),
        max_wheel_speed_mps=st.floats(0.8, 4.0),
    ),
    st.floats(0.0, 5.0),
    st.floats(-10.0, 10.0),
)
def test_limiters_hold_the_configured_vehicle(vehicle: VehicleParams, v: float, w: float) -> None:
    p = LimiterParams.for_vehicle(vehicle)
    assert p.max_wheel_speed_mps == vehicle.max_wheel_speed_mps
    lv, lw = limit_command(v, w, p)
    # The wheel pairs of THIS vehicle (its half track): never backwards, the inner one keeps
    # 5.3's least speed, the outer one within this vehicle's top speed (the floor aside).
    vl, vr = wheel_speeds(lv, lw, vehicle.half_track_m)
    assert vl >= -1e-12 and vr >= -1e-12
    if lv >= p.min_wheel_speed_mps:
        assert min(vl, vr) >= p.min_wheel_speed_mps - 1e-9
    if abs(lw) * vehicle.half_track_m <= vehicle.max_wheel_speed_mps * p.linear_floor_fraction:
        assert max(vl, vr) <= vehicle.max_wheel_speed_mps + 1e-9
    # The angular limit is this vehicle's: (v − v_min)/c with its c.
    expected = (1.0 - p.min_wheel_speed_mps) / vehicle.half_track_m
    assert angular_velocity_limit(1.0, 99.0, p) == pytest.approx(expected)


def test_limiters_follow_track_and_top_speed() -> None:
    wide = LimiterParams.for_vehicle(dataclasses.replace(ROBUROC4, half_track_m=0.68))
    slow = LimiterParams.for_vehicle(dataclasses.replace(ROBUROC4, max_wheel_speed_mps=1.295))
    assert LimiterParams() == LimiterParams.for_vehicle(ROBUROC4)
    # Twice the half track: half the yaw rate for the same inner-wheel margin.
    assert angular_velocity_limit(1.0, 9.0, wide) == pytest.approx(
        angular_velocity_limit(1.0, 9.0, P) / 2
    )
    # Half the top speed: the linear limiter caps there (and floors at half of it).
    assert linear_velocity_limit(3.0, 0.0, slow) == pytest.approx(1.295)
    assert linear_velocity_limit(3.0, 9.0, slow) == pytest.approx(1.295 / 2)
