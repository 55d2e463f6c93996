"""Helmsman guidance (5.1): aim point, continuity at l, error sign, stopping rule."""

from __future__ import annotations

import math

import pytest

from altar.estimation.measurements import Estimate
from altar.guidance import RouteView, available_controllers, make_controller
from altar.guidance.helmsman import Helmsman, HelmsmanParams, aim_distance, helmsman_geometry
from altar.planning import Route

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
