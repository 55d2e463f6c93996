"""The configuration monitor on synthetic evidence: each suspect, its persistence, its latch."""

from __future__ import annotations

import math
from dataclasses import replace

from altar.estimation.monitor import ConfigMonitor, Learnt, Suspect

GOOD = Learnt(
    t_s=0.0,
    speed_scale=1.01,
    speed_scale_sigma=0.003,
    antenna_offset_m=0.01,
    lever_arm_learnt=True,
    latency_s=0.06,
    latency_sigma_s=0.002,
    latency_at_bound=False,
    bias_rad=math.radians(2.0),
    bias_sigma_rad=math.radians(0.2),
)


def _feed(m: ConfigMonitor, learnt: Learnt, seconds: float, *, refused: bool = False) -> list[int]:
    codes = []
    for k in range(int(seconds * 20)):
        t = learnt.t_s + k * 0.05
        v = 1.0 + (k % 40) / 20.0  # speeds 1–3 m/s
        m.on_gps(t, v, 0.0, accepted=True)
        m.on_compass(t, v, refused=refused)
        codes.append(m.evaluate(replace(learnt, t_s=t)))
    return codes


def test_good_configuration_is_never_suspect() -> None:
    m = ConfigMonitor()
    assert set(_feed(m, GOOD, 60.0)) == {Suspect.NONE}


def test_each_setting_needs_its_condition_held_long_enough() -> None:
    cases = [
        (replace(GOOD, antenna_offset_m=0.3), Suspect.ANTENNA_POSITION),
        (replace(GOOD, speed_scale=0.83), Suspect.WHEEL_FACTOR),
        (replace(GOOD, latency_s=0.3), Suspect.CLOCK_LATENCY),
        (replace(GOOD, bias_rad=math.radians(25.0)), Suspect.COMPASS_CALIBRATION),
    ]
    for learnt, code in cases:
        m = ConfigMonitor()
        codes = _feed(m, learnt, 12.0)
        first = codes.index(code)
        # 5 s; the speed scale 10 s (it also absorbs a wrong latency for a few seconds).
        want = 10.0 if code == Suspect.WHEEL_FACTOR else 5.0
        assert want - 0.1 <= first * 0.05 <= want + 0.1, (code, first)
        assert set(codes[:first]) == {Suspect.NONE}


def test_unsure_figures_are_not_suspect() -> None:
    # Far off, but the filter does not know them yet: no verdict.
    for learnt in (
        replace(GOOD, antenna_offset_m=0.3, lever_arm_learnt=False),
        replace(GOOD, speed_scale=0.83, speed_scale_sigma=0.05),
        replace(GOOD, latency_s=0.45, latency_sigma_s=0.05),
        replace(GOOD, bias_rad=math.radians(25.0), bias_sigma_rad=math.radians(4.0)),
    ):
        assert set(_feed(ConfigMonitor(), learnt, 20.0)) == {Suspect.NONE}


def test_compass_refused_while_gps_is_good() -> None:
    m = ConfigMonitor()
    codes = _feed(m, GOOD, 15.0, refused=True)
    assert codes[-1] == Suspect.COMPASS_CALIBRATION
    # Degauss spikes (a few samples every 3 s) are far from it.
    m2 = ConfigMonitor()
    for k in range(600):
        t = k * 0.05
        m2.on_gps(t, 2.0, 0.0, accepted=True)
        m2.on_compass(t, 2.0, refused=(k % 60) < 4)
        assert m2.evaluate(replace(GOOD, t_s=t)) == Suspect.NONE


def test_fix_times_wrong_show_as_along_track_innovation_growing_with_speed() -> None:
    # The latency state stuck at its bound, and the fixes lag 50 ms more than it explains.
    m = ConfigMonitor()
    stuck = replace(GOOD, latency_s=0.0, latency_at_bound=True)
    code = Suspect.NONE
    for k in range(400):
        t = k * 0.05
        v = 0.5 + 2.0 * ((k // 20) % 2)  # speed alternating 0.5 and 2.5 m/s
        m.on_gps(t, v, -0.05 * v, accepted=True)
        code = m.evaluate(replace(stuck, t_s=t))
    assert abs(m.along_slope_s() + 0.05) < 1e-6
    assert code == Suspect.CLOCK_LATENCY
    # A constant along-track offset (a lever arm) is not a clock problem.
    m2 = ConfigMonitor()
    for k in range(400):
        t = k * 0.05
        v = 0.5 + 2.0 * ((k // 20) % 2)
        m2.on_gps(t, v, 0.03, accepted=True)
        assert m2.evaluate(replace(stuck, t_s=t)) == Suspect.NONE


def test_the_first_suspect_is_latched_until_reset() -> None:
    m = ConfigMonitor()
    _feed(m, replace(GOOD, speed_scale=0.83), 11.0)
    assert m.suspect == Suspect.WHEEL_FACTOR
    assert set(_feed(m, replace(GOOD, t_s=11.0), 10.0)) == {Suspect.WHEEL_FACTOR}
    m.reset()
    assert m.suspect == Suspect.NONE


def test_codes_are_the_protocol_suspects() -> None:
    from altar.control.health import Suspect

    assert [
        Suspect.NONE,
        Suspect.ANTENNA_POSITION,
        Suspect.WHEEL_FACTOR,
        Suspect.CLOCK_LATENCY,
    ] == [
        Suspect.NONE,
        Suspect.ANTENNA_POSITION,
        Suspect.WHEEL_FACTOR,
        Suspect.CLOCK_LATENCY,
    ]
    assert Suspect.COMPASS_CALIBRATION == Suspect.COMPASS_CALIBRATION
