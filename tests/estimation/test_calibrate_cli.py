"""`altar calibrate iron`: a recorded turn (the emulator's bytes) gives back the distortion."""

from __future__ import annotations

import pytest

from altar.cli import main
from altar.estimation.calibration import parse_calibration
from altar.estimation.magnetometer import IronCalibration
from altar.sim.compass_emulator import Os5000Device, Os5000Params


def test_fit_from_a_recorded_turn_writes_the_iron_and_keeps_the_offset(tmp_path, capsys):
    distortion = IronCalibration((20.0, -30.0), ((1.1, 0.05), (0.05, 0.9)))
    device = Os5000Device(Os5000Params(iron=distortion))
    capture = tmp_path / "turn.nmea"
    capture.write_bytes(b"".join(device.sentence(h * 2.0) for h in range(180)))
    cal_file = tmp_path / "calibration.toml"
    cal_file.write_text(
        "heading_offset_deg = 3.5\nhard_iron = [0.0, 0.0]\nsoft_iron = [1.0, 1.0]\n"
        'source = "before"\ncreated = 2026-01-01T00:00:00Z\n'
    )
    assert main(["calibrate", "iron", str(capture), "--calibration", str(cal_file)]) == 0
    assert "run calibration mode (3) again" in capsys.readouterr().out
    cal = parse_calibration(cal_file.read_text())
    assert cal.heading_offset_deg == 3.5
    assert cal.iron.hard_iron == pytest.approx(distortion.hard_iron, abs=0.05)
    # The fitted calibration maps the raw readings back onto the circle of radius 100.
    for h in (0.0, 77.0, 190.0, 300.0):
        x, y = cal.iron.apply(*device.raw_field(h))
        assert (x * x + y * y) ** 0.5 == pytest.approx(100.0, abs=0.5)


def test_a_partial_turn_is_refused(tmp_path, capsys):
    device = Os5000Device(Os5000Params())
    capture = tmp_path / "half.nmea"
    capture.write_bytes(b"".join(device.sentence(h * 1.0) for h in range(120)))
    assert main(["calibrate", "iron", str(capture), "--calibration", str(tmp_path / "c.toml")]) == 1
    assert "covers" in capsys.readouterr().err
    assert not (tmp_path / "c.toml").exists()
