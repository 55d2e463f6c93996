"""Faults through the running robot (the simulated `altar robot`: real runtime and drivers,
byte-level emulators, an MCC on loopback): what it sends, how far it runs on, what comes back by
itself and what waits for the MCC. Figures are robot time and the true trajectory. A starved
machine may trip a second failsafe beside the one under test, so each test looks for its own
code rather than the exact list."""

from __future__ import annotations

import asyncio

import pytest

from altar.sim.robot_faults import CASES, FaultCase, measure_case

#: Braking alone from 2.59 m/s at 2.73 m/s² (docs/safety.md).
BRAKING_M = 1.23
TIME_SCALE = 5.0
AT_S = 9.0


def _case(name: str) -> FaultCase:
    return next(c for c in CASES if c.name.startswith(name))


def _run(name: str):  # type: ignore[no-untyped-def]
    return asyncio.run(measure_case(_case(name), TIME_SCALE, AT_S))


def test_gps_unplugged_is_bridged_2_s_then_stops_and_waits_for_the_mcc() -> None:
    f = _run("GPS unplugged")
    assert f.speed_at_fault_mps > 2.5
    assert {0x03, 0x08} <= set(f.codes)
    assert f.after(0x03) == pytest.approx(2.0, abs=0.2)  # the 2 s dead-reckoning bridge
    assert f.stop_distance_m is not None and f.stop_distance_m < 2.2 * 2.6 + 2.0
    if f.codes[0] == 0x03:  # stopped by this failsafe: it drove on through the bridge
        assert f.stop_distance_m > 2.0 * 2.5
    assert f.data_back_s is not None  # the driver reopened the replugged port by itself
    assert not f.moved_by_itself
    assert f.mcc_resume == "Set mode 1 resumes"


def test_a_base_reboot_is_read_again_and_the_robot_resumes_on_set_mode() -> None:
    f = _run("base reboot")
    assert {0x06, 0x08} <= set(f.codes)
    assert f.after(0x06) == pytest.approx(0.5, abs=0.25)  # the 0.5 s feedback timeout
    # A base without power stops its wheels at once: the braking distance alone.
    assert f.stop_distance_m == pytest.approx(BRAKING_M, abs=0.3)
    assert f.data_back_s is not None  # directory, properties, subscriptions read again
    assert f.mcc_resume == "Set mode 1 resumes"


def test_udp_lost_both_ways_runs_on_until_the_base_watchdog() -> None:
    f = _run("base UDP loss 100 %")
    assert {0x06, 0x08} <= set(f.codes)
    # The zero command is lost too: the base's own 1 s watchdog stops the wheels.
    assert f.stop_distance_m is not None and f.stop_distance_m > BRAKING_M + 0.9 * 2.5
    assert f.mcc_resume == "Set mode 1 resumes"


def test_compass_garbage_stops_within_the_heading_timeout() -> None:
    f = _run("compass garbage")
    assert {0x05, 0x08} <= set(f.codes)
    assert f.after(0x05) == pytest.approx(0.5, abs=0.25)  # the 0.5 s heading timeout
    assert f.data_back_s is not None
    assert f.mcc_resume == "Set mode 1 resumes"
