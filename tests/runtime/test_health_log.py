"""What the hardware launcher logs of the chain's health: once settled, then on change."""

from __future__ import annotations

import math

import pytest

from altar.control.health import ChainHealth, Suspect
from altar.runtime.health_log import HealthLog, system_minus_gps_s

SETTLED = ChainHealth(
    gps_latency_s=0.05,
    clock_offset_s=-3600.3,  # robot clock − GPS time
    antenna_x_m=-0.5,
    antenna_y_m=0.3,
    clock_settled=True,
)


def texts(lines):
    return [line.text for line in lines]


def test_nothing_before_the_clock_settles():
    log = HealthLog()
    assert log.update(ChainHealth(), 1000.0) == []
    assert log.update(ChainHealth(gps_latency_s=0.05), 1000.0) == []


def test_system_clock_offset_latency_and_lever_arm_once_settled_then_on_change():
    log = HealthLog()
    # The system clock reads robot time + 3600.3 + 12.5 s: it is 12.5 s ahead of GPS time.
    first = texts(log.update(SETTLED, 3600.3 + 12.5))
    assert first[0] == "system clock is +12.500 s off GPS time"
    assert "GPS latency 50 ms" in first
    assert "antenna lever arm (configured): x -0.500 m forward, y +0.300 m left" in first
    assert any(t.startswith("learnt scales") for t in first)
    assert log.update(SETTLED, 3600.3 + 12.5 + 0.01) == []  # within tolerance: quiet
    moved = ChainHealth(
        gps_latency_s=0.07,
        clock_offset_s=-3600.3,
        antenna_x_m=-0.48,
        antenna_y_m=0.3,
        clock_settled=True,
        lever_arm_learnt=True,
    )
    again = texts(log.update(moved, 3600.3 + 12.5 - 2.0))  # an NTP step of the system clock
    assert again[0] == "system clock is +10.500 s off GPS time"
    assert "GPS latency 70 ms" in again
    assert "antenna lever arm (learnt): x -0.480 m forward, y +0.300 m left" in again


def test_suspect_is_a_warning_at_once_and_its_end_is_logged():
    log = HealthLog()
    lines = log.update(ChainHealth(suspect=Suspect.ANTENNA_POSITION), 0.0)
    assert [(x.warning, x.text) for x in lines] == [
        (True, "configuration suspect: antenna position (system error 0x0A; check robot.toml)")
    ]
    assert log.update(ChainHealth(suspect=Suspect.ANTENNA_POSITION), 0.0) == []
    assert texts(log.update(ChainHealth(), 0.0)) == ["configuration no longer suspect"]


@pytest.mark.parametrize(
    ("system_minus_robot", "robot_minus_gps", "expected"),
    [
        (100.0, -100.0, 0.0),
        (0.0, 3600.3, 3600.3),
        (80000.0, 10000.0, 80000.0 + 10000.0 - 86400.0),  # wrapped to ±12 h
    ],
)
def test_system_minus_gps(system_minus_robot, robot_minus_gps, expected):
    h = ChainHealth(clock_offset_s=robot_minus_gps, clock_settled=True)
    assert system_minus_gps_s(h, system_minus_robot) == pytest.approx(expected)
    assert math.isnan(system_minus_gps_s(ChainHealth(), system_minus_robot))
