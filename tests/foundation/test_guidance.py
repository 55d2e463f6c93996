"""Helmsman guidance (5.1): aim point, continuity at l, error sign, stopping rule."""

from __future__ import annotations

import dataclasses
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from altar.estimation.measurements import Estimate
from altar.guidance import RouteView, available_controllers, make_controller
from altar.guidance.default import PrecisionGuidance, PrecisionParams
from altar.guidance.helmsman import Helmsman, HelmsmanParams, aim_distance, helmsman_geometry
from altar.guidance.p_control import HelmsmanGains
from altar.guidance.pure_pursuit import PurePursuitParams
from altar.guidance.rpp import RppParams
from altar.guidance.stanley import StanleyParams
from altar.planning import Route, change_segment_distance, next_angle
from altar.planning.corner import CornerLimits, plan_corner
from altar.vehicle import ROBUROC4, VehicleParams

P = HelmsmanParams()


def test_aim_distance_is_continuous_at_l():
    assert P.l_m == P.c_h * P.k_m
    below = aim_distance(P.l_m, P)
    above = aim_distance(math.nextafter(P.l_m, math.inf), P)
    assert below == pytest.approx(above) == P.k_m
    assert aim_distance(2.0, P) == 1.0
    assert aim_distance(100.0, P) == 2.0


def test_geometry_projection_aim_and_error():
    g = helmsman_geometry((0, 0), (20, 0), (5.0, 1.0), 0.0, P)
    assert g.projection == pytest.approx((5.0, 0.0))
    assert g.aim == pytest.approx((7.0, 0.0))
    assert g.reference_rad == pytest.approx(math.atan2(-1.0, 2.0))
    assert g.error_rad < 0  # left of the line: turn right
    assert g.cross_track_m == pytest.approx(1.0)
    assert g.distance_m == pytest.approx(math.hypot(15, 1))
    g = helmsman_geometry((0, 0), (20, 0), (18.0, -0.5), 0.0, P)
    assert g.aim == pytest.approx((19.0, 0.0))  # within l: half the distance left
    assert g.error_rad > 0  # right of the line: turn left (positive)


def test_error_wraps_to_minus_pi_pi():
    g = helmsman_geometry((0, 0), (10, 0), (0, 0), math.pi, P)
    assert g.error_rad == pytest.approx(math.pi)
    g = helmsman_geometry((0, 0), (10, 0), (0, 0.01), -math.pi + 0.1, P)
    assert -math.pi < g.error_rad <= math.pi


def _estimate(x, y, h):
    return Estimate(0.0, x, y, h, 0.0, 0.0, 0.0, 0.0, 3, 12)


def test_helmsman_commands_and_segment_change():
    r = Route()
    for p in [(0, 0), (20, 0), (20, 20)]:
        r.add(*p)
    h = Helmsman()
    seg = r.active_segment()
    cmd = h.step(0.0, _estimate(0, 0, 0), RouteView(seg, r.next_segment(), 1.0))
    assert cmd.v_mps == 2.59 and cmd.omega_radps == 0.0 and not cmd.advance
    assert seg.change_distance_m == pytest.approx(1.02)
    cmd = h.step(0.0, _estimate(18.99, 0, 0), RouteView(seg, None, 1.0))
    assert cmd.advance
    cmd = h.step(0.0, _estimate(5, 0, 0), RouteView(seg, None, 0.5))
    assert cmd.v_mps == pytest.approx(1.295)


def test_stopping_rule_at_the_last_waypoint():
    r = Route()
    r.add(0, 0)
    r.add(10, 0)
    h = Helmsman()
    seg = r.active_segment()
    cmd = h.step(0.0, _estimate(9.995, 0.0, 0.0), RouteView(seg))
    assert cmd.finished and cmd.v_mps == 0.0
    cmd = h.step(0.0, _estimate(9.5, 0.0, 0.0), RouteView(seg))
    assert not cmd.finished and cmd.v_mps == pytest.approx(0.5)


def test_registry():
    assert {"helmsman", "default"} <= set(available_controllers())
    assert make_controller("helmsman").name == "helmsman"
    with pytest.raises(ValueError, match="unknown controller 'nope'"):
        make_controller("nope")


# --- the configured vehicle reaches every law ----------------------------------------------------

LAWS = ("helmsman", "default", "pure_pursuit", "stanley", "rpp")

vehicles = st.builds(
    VehicleParams,
    half_track_m=st.floats(0.2, 0.8),
    max_wheel_speed_mps=st.floats(0.5, 4.0),
    wheel_decel_mps2=st.floats(0.5, 5.0),
    measured_max_yaw_rate_radps=st.floats(1.0, 5.5),
)


def _two_legs() -> Route:
    r = Route()
    for p in [(0, 0), (60, 0), (60, 60)]:
        r.add(*p)
    return r


@settings(max_examples=15, deadline=None)
@given(vehicle=vehicles, scale=st.floats(0.3, 1.0))
def test_every_law_cruises_at_the_configured_top_speed(vehicle: VehicleParams, scale: float):
    r = _two_legs()
    view = RouteView(r.active_segment(), r.next_segment(), scale)
    v_top = scale * vehicle.max_wheel_speed_mps
    est = Estimate(0.0, 10.0, 0.0, 0.0, v_top, 0.0, 0.0, 0.0, 3, 12)
    for name in LAWS:
        cmd = make_controller(name, vehicle).step(0.0, est, view)
        assert cmd.v_mps == pytest.approx(v_top), name
        # The RobuROC4's figures give another speed whenever the vehicle's differ.
        if abs(vehicle.max_wheel_speed_mps - ROBUROC4.max_wheel_speed_mps) > 1e-6:
            theirs = make_controller(name).step(0.0, est, view)
            assert theirs.v_mps != pytest.approx(cmd.v_mps), name


@settings(max_examples=15, deadline=None)
@given(vehicle=vehicles, scale=st.floats(0.3, 1.0), heading=st.floats(0.6, 2.5))
def test_every_law_keeps_to_the_configured_yaw_rate(
    vehicle: VehicleParams, scale: float, heading: float
):
    r = _two_legs()
    view = RouteView(r.active_segment(), r.next_segment(), scale)
    cap = scale * vehicle.measured_max_yaw_rate_radps
    est = Estimate(0.0, 10.0, 0.0, -heading, 1.0, 0.0, 0.0, 0.0, 3, 12)
    for name in LAWS:
        cmd = make_controller(name, vehicle).step(0.0, est, view)
        assert abs(cmd.omega_radps) <= cap + 1e-9, name
    # The helmsman saturates: K_ω·θ_e beyond the cap gives exactly the cap.
    h = make_controller("helmsman", vehicle).step(0.0, est, view)
    g = helmsman_geometry((0, 0), (60, 0), (10.0, 0.0), -heading, P)
    if P.gains.k_omega * abs(g.error_rad) > cap:
        assert h.omega_radps == pytest.approx(cap)


@settings(max_examples=30, deadline=None)
@given(vehicle=vehicles, d=st.floats(0.05, 3.0))
def test_plain_baselines_brake_at_the_configured_deceleration(vehicle: VehicleParams, d: float):
    r = Route()
    r.add(0, 0)
    r.add(20, 0)
    view = RouteView(r.active_segment())
    est = Estimate(0.0, 20.0 - d, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 3, 12)
    expected = min(vehicle.max_wheel_speed_mps, math.sqrt(2.0 * vehicle.wheel_decel_mps2 * d))
    for name in ("pure_pursuit", "stanley"):
        assert make_controller(name, vehicle).step(0.0, est, view).v_mps == pytest.approx(expected)


@settings(max_examples=10, deadline=None)
@given(speed=st.floats(0.3, 0.9), track=st.floats(1.2, 2.0))
def test_corner_limits_follow_the_vehicle(speed: float, track: float):
    a, b, c = (0.0, 0.0), (20.0, 0.0), (20.0, 20.0)
    change = change_segment_distance(next_angle(a, b, c), 20.0)
    base = plan_corner(a, b, c, change, limits=CornerLimits.for_vehicle(ROBUROC4))
    slow_vehicle = dataclasses.replace(
        ROBUROC4, max_wheel_speed_mps=speed * ROBUROC4.max_wheel_speed_mps
    )
    slow = plan_corner(a, b, c, change, limits=CornerLimits.for_vehicle(slow_vehicle))
    wide_vehicle = dataclasses.replace(ROBUROC4, half_track_m=track * ROBUROC4.half_track_m)
    wide = plan_corner(a, b, c, change, limits=CornerLimits.for_vehicle(wide_vehicle))
    assert base is not None and slow is not None and wide is not None
    # A turn is never planned faster than the vehicle can drive, and a slower vehicle turns
    # slower wherever its top speed is below the RobuROC4's turn speed.
    assert slow.speed_mps <= min(slow_vehicle.max_wheel_speed_mps, base.speed_mps)
    if slow_vehicle.max_wheel_speed_mps < base.speed_mps:
        assert slow.speed_mps < base.speed_mps
    # A wider track needs more wheel-speed difference for the same yaw rate: a slower turn.
    assert wide.speed_mps < base.speed_mps


def test_defaults_are_the_roburoc4s():
    # Existing call sites that build parameters without a vehicle get the RobuROC4's figures.
    assert CornerLimits() == CornerLimits.for_vehicle(ROBUROC4)
    assert HelmsmanParams() == HelmsmanParams.for_vehicle(ROBUROC4)
    assert HelmsmanGains() == HelmsmanGains.for_vehicle(ROBUROC4)
    assert PurePursuitParams() == PurePursuitParams.for_vehicle(ROBUROC4)
    assert StanleyParams() == StanleyParams.for_vehicle(ROBUROC4)
    assert RppParams() == RppParams.for_vehicle(ROBUROC4)
    default = make_controller("default")
    assert isinstance(default, PrecisionGuidance) and default.params == PrecisionParams()
