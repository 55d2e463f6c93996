"""OS5000 emulator, sans-IO: raw fields through the inverse distortion, the ESC dialogue."""

from __future__ import annotations

import math
from dataclasses import dataclass

import pytest

from altar.estimation.calibration import CompassCalibration, fit_iron
from altar.estimation.magnetometer import IronCalibration, heading_mag_deg
from altar.nmea import Hdt, Ohpr, OhprLayout, parse_sentence
from altar.sim.compass_emulator import Os5000Device, Os5000Params


@dataclass(frozen=True)
class Reading:
    t_s: float
    heading_deg: float


def test_ohpr_raw_fields_give_back_the_heading_through_table_6_6() -> None:
    dev = Os5000Device()
    for h in (0.0, 33.3, 90.0, 181.7, 270.0, 359.9):
        s = parse_sentence(dev.sentence(h))
        assert isinstance(s, Ohpr) and s.heading_deg == pytest.approx(h)
        assert heading_mag_deg(s.mx, s.my) == pytest.approx(h, abs=0.02)  # type: ignore[arg-type]


def test_general_distortion_is_undone_by_a_fit_of_a_recorded_turn() -> None:
    truth = IronCalibration((-20.0, 44.0), ((1.2, 0.15), (0.15, 0.8)))
    dev = Os5000Device(Os5000Params(iron=truth))
    turn = []
    for k in range(90):
        s = parse_sentence(dev.sentence(4.0 * k))
        assert isinstance(s, Ohpr)
        turn.append((s.mx, s.my))
    fit = fit_iron(turn)  # type: ignore[arg-type]
    cal = CompassCalibration(iron=fit.iron)
    for h in (10.0, 100.0, 200.0, 300.0):
        mx, my = dev.raw_field(h)
        assert heading_mag_deg(mx, my, cal.iron) == pytest.approx(h, abs=0.1)


def test_mirrored_axis_turns_the_other_way() -> None:
    identity = IronCalibration((0, 0), ((1, 0), (0, 1)))
    dev = Os5000Device(Os5000Params(mirrored=True, iron=identity))
    a, b = (heading_mag_deg(*dev.raw_field(h), identity) for h in (10.0, 20.0))
    assert math.isclose((a - b) % 360, 10.0, abs_tol=1e-6)


def test_rate_mask_and_formats() -> None:
    dev = Os5000Device(Os5000Params(rate=10, mask=321))
    out = dev.readings([Reading(k * 0.05, 12.0) for k in range(20)])
    assert out.count(b"$OHPR ") == 10
    line = out.split(b"\r\n")[0]
    assert line.endswith(b",*" + line[-2:]) and len(line.split(b",")) == 8
    assert isinstance(parse_sentence(line, OhprLayout(321)), Ohpr)
    dev.values["*"] = 4
    assert parse_sentence(dev.sentence(212.4)) == Hdt("HC", 212.4)
    dev.values["R"] = 0
    assert dev.readings([Reading(10.0, 1.0)]) == b""


def test_dialogue_query_abort_write_and_baud_after_power_cycle() -> None:
    dev = Os5000Device()
    out = dev.receive(b"\x1bX")
    assert out == b"CMD:X\r\nOutput Fields (0..8191)=65\r\nValue and Enter, or Esc\r\n"
    assert dev.in_dialogue and dev.readings([Reading(0.0, 1.0)]) == b""  # output paused
    assert dev.receive(b"\x1b") == b"\r\n" and not dev.in_dialogue and dev.flash_writes == 0
    dev.receive(b"\x1bX")
    assert dev.receive(b"321 ") == b"321\r\nFlash Write\r\n" and dev.values["X"] == 321
    dev.receive(b"\x1bX")
    assert b"out of range" in dev.receive(b"512\r")  # a reserved bit
    dev.receive(b"\x1bB")
    dev.receive(b"6 ")
    assert dev.values["B"] == 6 and dev.baud_active == 3
    dev.power_cycle()
    assert dev.baud_active == 6
