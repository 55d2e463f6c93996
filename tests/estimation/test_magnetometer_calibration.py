"""Calibration mode (eq. 6.1), mirrored-axis check, ellipse fit, calibration file."""

from __future__ import annotations

import math
import random
from datetime import UTC, datetime

import pytest

from altar.estimation.calibration import (
    CalibrationError,
    CalibrationMode,
    CompassCalibration,
    HeadingOffsetEstimator,
    MirrorCheck,
    MirrorVerdict,
    circular_mean,
    dump_calibration,
    fit_iron,
    parse_calibration,
)
from altar.estimation.magnetometer import IronCalibration, heading_mag_deg
from altar.geo import wrap_angle


def test_circular_mean_across_pi() -> None:
    a = [math.pi - 0.01, -math.pi + 0.01, math.pi - 0.02, -math.pi + 0.02]
    assert abs(wrap_angle(circular_mean(a) - math.pi)) < 1e-12
    with pytest.raises(ValueError):
        circular_mean([0.0, math.pi])


def test_offset_from_60_successive_headings_above_2_mps() -> None:
    est = HeadingOffsetEstimator()
    rng = random.Random(1)
    true = math.radians(178.0)  # near ±π: an arithmetic mean would fail
    mount = math.radians(7.0)
    results = []
    for i in range(59):
        assert est.update(wrap_angle(true + rng.gauss(0, 0.01)), 2.5, true - mount) is None
        assert est.collected == i + 1
    results.append(est.update(true, 2.5, true - mount))
    r = results[0]
    assert r is not None and r.samples == 60
    assert r.offset_deg == pytest.approx(7.0, abs=0.1)
    assert r.gps_spread_rad < 0.02
    assert est.collected == 0  # a new window starts


def test_slow_reading_restarts_the_window() -> None:
    est = HeadingOffsetEstimator()
    for _ in range(59):
        est.update(0.0, 2.2, 0.0)
    assert est.update(0.0, 1.9, 0.0) is None and est.collected == 0
    assert est.update(0.0, 2.0, 0.0) is None and est.collected == 0  # "above 2 m/s"


def _turn(n: int, sign: float) -> list[tuple[float, float]]:
    # GPS course turning left 2° per sample; the compass turning with `sign`
    return [(math.radians(2 * i), sign * math.radians(2 * i) + 0.3) for i in range(n)]


def test_mirror_check_detects_a_mirrored_axis_and_blocks_the_offset() -> None:
    mode = CalibrationMode()
    status = None
    for gps, mag in _turn(60, -1.0):
        status = mode.update(gps, 2.5, mag)
    assert status is not None and status.mirror is MirrorVerdict.MIRRORED
    assert status.offset is None  # reported, not silently offset


def test_mirror_check_consistent_turn() -> None:
    check = MirrorCheck()
    for gps, mag in _turn(40, 1.0):
        check.update(gps, 1.0, mag)
    assert check.verdict is MirrorVerdict.CONSISTENT and check.disagree == 0
    assert MirrorCheck().verdict is MirrorVerdict.UNKNOWN


def _distorted_turn(
    iron: IronCalibration, n: int = 120, noise: float = 0.0, arc_deg: float = 360.0
) -> list[tuple[float, float]]:
    rng = random.Random(3)
    pts = []
    for i in range(n):
        a = math.radians(arc_deg * i / n)
        x, y = 100 * math.cos(a) + rng.gauss(0, noise), 100 * math.sin(a) + rng.gauss(0, noise)
        pts.append(iron.invert(x, y))
    return pts


def test_fit_recovers_table_6_6_from_a_turn() -> None:
    truth = IronCalibration()  # table 6.6
    fit = fit_iron(_distorted_turn(truth))
    assert fit.iron.hard_iron == pytest.approx(truth.hard_iron, abs=1e-6)
    assert fit.iron.soft_iron[0] == pytest.approx(truth.soft_iron[0], abs=1e-9)
    assert fit.iron.soft_iron[1] == pytest.approx(truth.soft_iron[1], abs=1e-9)
    assert fit.rms_residual < 1e-6 and fit.coverage_deg > 350


def test_fit_general_soft_iron_with_noise_and_a_spike() -> None:
    truth = IronCalibration((-20.0, 44.0), ((1.2, 0.15), (0.15, 0.8)))
    pts = _distorted_turn(truth, n=200, noise=0.5)
    pts[50] = (pts[50][0] + 40.0, pts[50][1])  # a degauss spike
    fit = fit_iron(pts)
    assert fit.iron.hard_iron == pytest.approx(truth.hard_iron, abs=0.3)
    assert fit.used == 199
    errors = []
    for i in range(36):
        a = math.radians(10 * i)
        raw = truth.invert(100 * math.cos(a), 100 * math.sin(a))
        errors.append(abs(wrap_angle(math.radians(heading_mag_deg(*raw, fit.iron)) - a)))
    assert max(errors) < math.radians(0.5)


def test_fit_refuses_a_partial_turn() -> None:
    with pytest.raises(CalibrationError, match="covers"):
        fit_iron(_distorted_turn(IronCalibration(), arc_deg=180.0), min_coverage_deg=270)
    with pytest.raises(CalibrationError, match="at least 10"):
        fit_iron([(1.0, 2.0)] * 5)


def test_calibration_file_round_trip() -> None:
    cal = CompassCalibration(
        heading_offset_deg=-3.25,
        iron=IronCalibration((1.5, -2.25), ((1.1, 0.05), (0.05, 0.9))),
        source='fit of "turn 3"\nfield',
        created=datetime(2026, 5, 1, 12, 30, tzinfo=UTC),
    )
    text = dump_calibration(cal)
    assert "created = 2026-05-01T12:30:00Z" in text
    assert parse_calibration(text) == cal


def test_calibration_file_scales_form_and_errors() -> None:
    text = (
        "heading_offset_deg = 2.5\nhard_iron = [36.5, -12.5]\nsoft_iron = [1.005, 0.851]\n"
        'source = "worksheet table 6.6"\ncreated = "2011-05-01T12:00:00+00:00"\n'
    )
    cal = parse_calibration(text)
    assert cal.iron == IronCalibration() and cal.heading_offset_deg == 2.5
    assert cal.heading_rad(136.5, -12.5) == pytest.approx(
        math.radians(90.0 + 2.5)  # compass 0° (θ_w = 0) → internal +90°, plus the offset
    )
    with pytest.raises(CalibrationError, match="unknown calibration key"):
        parse_calibration(text + "hard_irn = [0, 0]\n")
    with pytest.raises(CalibrationError, match="lacks: created"):
        parse_calibration(text.replace('created = "2011-05-01T12:00:00+00:00"\n', ""))
    with pytest.raises(CalibrationError, match="UTC offset"):
        parse_calibration(text.replace("+00:00", ""))
    with pytest.raises(CalibrationError, match="soft_iron"):
        parse_calibration(text.replace("[1.005, 0.851]", "[1, 2, 3]"))
    with pytest.raises(CalibrationError, match="not TOML"):
        parse_calibration("heading_offset_deg = ")
