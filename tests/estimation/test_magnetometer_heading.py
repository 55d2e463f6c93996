"""Worksheet 6.3 heading from raw Mx, My; table 6.6 calibration; eq. 6.2 offset."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from altar.estimation.magnetometer import (
    WORKSHEET_IRON,
    IronCalibration,
    apply_heading_offset,
    heading_mag_deg,
    mag_angle_rad,
    magnetometer_heading_rad,
    to_internal_rad,
)

IDENTITY = IronCalibration((0.0, 0.0), ((1.0, 0.0), (0.0, 1.0)))


@pytest.mark.parametrize(
    ("mx", "my", "deg"),
    [
        (1, 0, 0),
        (1, 1, 45),
        (0, 1, 90),
        (-1, 1, 135),
        (-1, 0, 180),
        (-1, -1, 225),
        (0, -1, 270),
        (1, -1, 315),
        (100, -1e-9, 360 - 5.7e-10),
    ],
)
def test_quadrants_including_mx_zero(mx: float, my: float, deg: float) -> None:
    assert math.degrees(mag_angle_rad(mx, my)) == pytest.approx(deg, abs=1e-6)


def test_no_direction_is_an_error() -> None:
    with pytest.raises(ValueError, match="no direction"):
        mag_angle_rad(0.0, 0.0)


@settings(max_examples=200, deadline=None)
@given(st.floats(-1e5, 1e5), st.floats(-1e5, 1e5))
def test_worksheet_conversion_equals_atan2(mx: float, my: float) -> None:
    if mx == 0 and my == 0:
        return
    theta = mag_angle_rad(mx, my)
    assert 0.0 <= theta < 2 * math.pi
    assert math.isclose(theta, math.atan2(my, mx) % (2 * math.pi), abs_tol=1e-12) or math.isclose(
        abs(theta - math.atan2(my, mx) % (2 * math.pi)), 2 * math.pi, abs_tol=1e-12
    )


def test_table_6_6_offsets_then_scalings() -> None:
    assert WORKSHEET_IRON.hard_iron == (36.5, -12.5)
    assert WORKSHEET_IRON.soft_iron == ((1.005, 0.0), (0.0, 0.851))
    # offset first, then scaling: (136.5 − 36.5)·1.005 = 100.5; (−12.5 + 12.5)·0.851 = 0
    assert WORKSHEET_IRON.apply(136.5, -12.5) == pytest.approx((100.5, 0.0))
    assert WORKSHEET_IRON.apply(36.5, 100.0) == pytest.approx((0.0, 112.5 * 0.851))
    assert heading_mag_deg(36.5, -12.5 + 100 / 0.851) == pytest.approx(90.0)


@settings(max_examples=100, deadline=None)
@given(st.floats(-500, 500), st.floats(-500, 500))
def test_invert_undoes_apply(x: float, y: float) -> None:
    iron = IronCalibration((12.0, -30.0), ((1.1, 0.2), (0.15, 0.9)))
    rx, ry = iron.invert(x, y)
    assert iron.apply(rx, ry) == pytest.approx((x, y), abs=1e-9)


def test_internal_convention_and_eq_6_2() -> None:
    # 90° compass (east) is 0 rad internal; 0° compass (north) is +π/2
    assert to_internal_rad(90.0) == pytest.approx(0.0)
    assert to_internal_rad(0.0) == pytest.approx(math.pi / 2)
    off = math.radians(10)
    assert apply_heading_offset(0.5, off, calibration_mode=False) == pytest.approx(0.5 + off)
    assert apply_heading_offset(0.5, off, calibration_mode=True) == 0.5
    assert apply_heading_offset(3.1, 0.1, False) == pytest.approx(3.2 - 2 * math.pi)


def test_whole_chain_with_identity_calibration() -> None:
    # calibrated vector at θ_w = 30° reads as compass 30° → internal 60°
    mx, my = math.cos(math.radians(30)), math.sin(math.radians(30))
    theta = magnetometer_heading_rad(mx, my, IDENTITY, offset_rad=math.radians(5))
    assert math.degrees(theta) == pytest.approx(65.0)


def test_bad_calibration_values() -> None:
    with pytest.raises(ValueError, match="singular"):
        IronCalibration((0, 0), ((1, 2), (2, 4)))
    with pytest.raises(ValueError, match="finite"):
        IronCalibration((math.nan, 0), ((1, 0), (0, 1)))
