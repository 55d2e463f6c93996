"""Corner planning: tangent at both ends, curvature continuous, within the wheel limits."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from altar.planning.corner import CornerLimits, plan_corner
from altar.planning.segments import change_segment_distance, next_angle

LIM = CornerLimits()


def _plan(turn_deg: float, yaw_scale: float = 1.0, speed_scale: float = 1.0):
    a, b = (0.0, 0.0), (20.0, 0.0)
    h = math.radians(turn_deg)
    c = (20.0 + 20.0 * math.cos(h), 20.0 * math.sin(h))
    change = change_segment_distance(next_angle(a, b, c), 20.0)
    return a, b, c, change, plan_corner(a, b, c, change, yaw_scale, speed_scale, LIM)


@pytest.mark.parametrize("turn_deg", [-161.6, -135.0, -90.0, -30.0, 20.0, 45.0, 90.0, 120.0])
def test_turn_joins_both_lines_tangentially(turn_deg: float) -> None:
    _, b, c, change, k = _plan(turn_deg)
    assert k is not None
    h2 = math.atan2(c[1] - b[1], c[0] - b[0])
    # Starts on the first line heading along it, ends on the second heading along it.
    assert abs(k.ys[0]) < 1e-9 and abs(k.headings[0]) < 1e-9 and abs(k.curvatures[0]) < 1e-9
    ex, ey = k.xs[-1] - b[0], k.ys[-1] - b[1]
    assert abs(-math.sin(h2) * ex + math.cos(h2) * ey) < 0.002
    assert abs(math.remainder(k.headings[-1] - h2, 2 * math.pi)) < 1e-4  # numeric integration
    assert abs(k.curvatures[-1]) < 1e-9
    # Curvature continuous: no jump between samples beyond the clothoid's slope.
    jumps = [abs(k.curvatures[i + 1] - k.curvatures[i]) for i in range(len(k.curvatures) - 1)]
    assert max(jumps) <= k.max_curvature_per_m / k.clothoid_m * k.step_m * 1.01 + 1e-9
    # Up to the change-segment distance the turn stays within the entry allowance of line 1.
    for x, y in zip(k.xs, k.ys, strict=True):
        if 20.0 - x > change:
            assert abs(y) <= LIM.entry_offset_m + 1e-6


@given(
    turn=st.floats(min_value=-170.0, max_value=170.0).filter(lambda d: abs(d) > 2.0),
    slip=st.floats(min_value=0.0, max_value=0.3),
    scale=st.sampled_from([0.5, 1.0]),
)
@settings(max_examples=25, deadline=None)
def test_wheel_limits_hold_in_every_turn(turn: float, slip: float, scale: float) -> None:
    *_, k = _plan(turn, 1.0 - slip, scale)
    assert k is not None
    c = LIM.half_track_m
    # The command the base gets is the path curvature divided by the yaw-rate scale.
    w_cmd = k.speed_mps * k.max_curvature_per_m / (1.0 - slip)
    assert k.speed_mps + c * w_cmd <= LIM.max_wheel_speed_mps + 1e-6
    assert k.speed_mps - c * w_cmd >= LIM.min_wheel_speed_mps - 1e-6  # never reversing (r.3)
    assert k.speed_mps <= scale * LIM.max_speed_mps + 1e-9
    assert k.speed_mps * k.max_curvature_per_m <= scale * LIM.max_yaw_rate_radps + 1e-6


def test_slip_lowers_the_turn_speed() -> None:
    fast = _plan(90.0, 1.0)[-1]
    slow = _plan(90.0, 0.7)[-1]
    assert fast is not None and slow is not None
    assert slow.speed_mps < fast.speed_mps


def test_straight_on_needs_no_corner() -> None:
    assert plan_corner((0, 0), (10, 0), (20, 0), 0.055) is None


def test_a_slow_vehicles_narrow_feasible_band_is_found():
    # At 0.326-0.328 of the RobuROC4's top speed the feasible turn speeds lie between the coarse
    # scan's 0.1 m/s samples; the fine rescan finds them (a property test drew 0.328125).
    import dataclasses

    from altar.planning.segments import change_segment_distance, next_angle
    from altar.vehicle.params import ROBUROC4

    a, b, c = (0.0, 0.0), (20.0, 0.0), (20.0, 20.0)
    change = change_segment_distance(next_angle(a, b, c), 20.0)
    for f in (0.326, 0.327, 0.328125):
        v = dataclasses.replace(ROBUROC4, max_wheel_speed_mps=f * ROBUROC4.max_wheel_speed_mps)
        corner = plan_corner(a, b, c, change, limits=CornerLimits.for_vehicle(v))
        assert corner is not None and corner.speed_mps <= v.max_wheel_speed_mps
