"""The fusion estimator: spikes rejected, bias and slip learnt, lever arm removed, gaps bridged."""

from __future__ import annotations

import math
import random
from dataclasses import replace

import pytest

from altar.estimation.fusion import FusionEstimate, FusionEstimator, FusionParams
from altar.estimation.measurements import (
    HeadingMeasurement,
    OdometryMeasurement,
    PositionMeasurement,
)
from altar.geo import wrap_angle

ANTENNA = (-0.5, 0.3)
HALF_TRACK = 0.34


def _drive(
    *,
    duration_s: float = 20.0,
    speed: float = 2.0,
    omega_odo: float = 0.0,
    yaw_scale: float = 1.0,
    bias_rad: float = math.radians(2.5),
    spikes: bool = False,
    latency_s: float = 0.0,
    outage: tuple[float, float] | None = None,
    seed: int = 1,
    clock_step: tuple[float, float] | None = None,
) -> tuple[FusionEstimator, list[tuple[float, FusionEstimate, tuple[float, float, float]]]]:
    """A synthetic vehicle fed to the estimator at 20 Hz, as the onboard chain would."""
    rng = random.Random(seed)
    est = FusionEstimator(FusionParams(antenna_m=ANTENNA, half_track_m=HALF_TRACK))
    x, y, th = 0.0, 0.0, math.radians(30.0)
    dt = 0.05
    w_true = omega_odo * yaw_scale
    queue: list[tuple[float, PositionMeasurement]] = []
    log = []
    for k in range(int(duration_s / dt) + 1):
        t_true = k * dt
        # The robot's clock (every stamp) jumps by clock_step[1] at clock_step[0].
        t = t_true + (clock_step[1] if clock_step and t_true >= clock_step[0] else 0.0)
        c, s = math.cos(th), math.sin(th)
        ax, ay = ANTENNA
        vx = speed * c - w_true * (s * ax + c * ay)
        vy = speed * s + w_true * (c * ax - s * ay)
        fix = PositionMeasurement(
            t_true,
            x + c * ax - s * ay + rng.gauss(0, 0.01),
            y + s * ax + c * ay + rng.gauss(0, 0.01),
            math.hypot(vx, vy),
            math.atan2(vy, vx),
        )
        queue.append((t_true + latency_s, fix))
        arrived = [f for ta, f in queue if ta <= t_true + 1e-9]
        queue = [(ta, f) for ta, f in queue if ta > t_true + 1e-9]
        if outage is None or not outage[0] <= t_true <= outage[1]:
            for f in arrived:
                # Placed on the robot's clock as the chain's ClockTracker does (the step known).
                est.on_position(replace(f, t_s=f.t_s + (t - t_true)), t)
        dev = 0.0
        if spikes:
            tau = (t_true - 1.5) % 3.0
            if t_true >= 1.5 and tau <= 0.2:
                dev = math.radians(12.0) * math.sin(math.pi * tau / 0.2)
        est.on_heading(HeadingMeasurement(t, th + bias_rad + dev + rng.gauss(0, 0.01)), t)
        vl, vr = speed - omega_odo * HALF_TRACK, speed + omega_odo * HALF_TRACK
        est.on_odometry(OdometryMeasurement(t, vl, vr), t)
        log.append((t_true, est.estimate(t), (x, y, th)))
        # True motion over the next cycle (exact arc).
        if abs(w_true) > 1e-9:
            r = speed / w_true
            x += r * (math.sin(th + w_true * dt) - math.sin(th))
            y -= r * (math.cos(th + w_true * dt) - math.cos(th))
        else:
            x += speed * c * dt
            y += speed * s * dt
        th = wrap_angle(th + w_true * dt)
    return est, log


def _errors(log: list[tuple[float, FusionEstimate, tuple[float, float, float]]], after: float):
    pos = [math.hypot(e.x_m - x, e.y_m - y) for t, e, (x, y, _) in log if t >= after]
    head = [abs(wrap_angle(e.heading_rad - th)) for t, e, (_, _, th) in log if t >= after]
    return max(pos), max(head)


def test_lever_arm_removed_and_bias_converges() -> None:
    _, log = _drive()
    pos, head = _errors(log, 5.0)
    # The antenna is 0.58 m from the centre; the estimate is of the centre.
    assert pos < 0.015
    assert head < math.radians(0.5)
    final = log[-1][1]
    assert abs(final.compass_bias_rad - math.radians(2.5)) < math.radians(0.3)


def test_degauss_spikes_rejected() -> None:
    est, log = _drive(spikes=True)
    # Six events of which each has three samples of 8.5°, 12°, 8.5°.
    assert est.compass_rejected >= 15
    pos, head = _errors(log, 3.0)
    assert head < math.radians(0.5)
    assert pos < 0.015


def test_spikes_rejected_standing_still() -> None:
    # No GPS course when still: the compass alone holds the heading, spikes must not pass.
    est, log = _drive(speed=0.0, spikes=True)
    assert est.compass_rejected >= 15
    _, head = _errors(log, 1.0)
    assert head < math.radians(4.0)  # the unknown bias of a still vehicle (prior 4°)
    ages = [e.heading_age_s for t, e, _ in log if t > 1.0]
    assert max(ages) < 0.5  # a rejected spike never trips the heading failsafe


def test_yaw_rate_scale_learnt_in_turns() -> None:
    _, log = _drive(omega_odo=0.8, yaw_scale=0.72, duration_s=15.0)
    assert abs(log[-1][1].yaw_rate_scale - 0.72) < 0.02
    pos, head = _errors(log, 5.0)
    assert pos < 0.02
    assert head < math.radians(0.7)


def test_latency_compensated() -> None:
    _, late = _drive(latency_s=0.1, omega_odo=0.5, yaw_scale=0.8)
    pos, head = _errors(late, 5.0)
    # 0.1 s at 2 m/s is 0.2 m behind: the stored-state update removes it.
    assert pos < 0.03
    assert head < math.radians(1.0)


def test_outage_bridged_with_honest_age() -> None:
    _, log = _drive(outage=(8.0, 9.5), omega_odo=0.3, yaw_scale=0.8)
    during = [(t, e) for t, e, _ in log if 8.0 <= t <= 9.5]
    assert max(e.position_age_s for _, e in during) >= 1.4
    assert max(e.position_age_s for _, e in during) < 2.0  # below the bridge limit
    assert max(e.heading_age_s for _, e in during) < 0.5
    # Dead reckoning with the learnt slip keeps the centre within a few centimetres.
    err = max(math.hypot(e.x_m - x, e.y_m - y) for t, e, (x, y, _) in log if 8.0 <= t <= 9.6)
    assert err < 0.06


@pytest.mark.parametrize("step_s", [0.8, -0.5])
def test_clock_step_rebased_not_dead_reckoned(step_s: float) -> None:
    est, log = _drive(omega_odo=0.3, yaw_scale=0.8, clock_step=(10.0, step_s))
    assert est.clock_steps == 1
    pos, head = _errors(log, 5.0)
    assert pos < 0.02
    assert head < math.radians(0.7)
    # No age jumps by the step: a failsafe would not trip.
    assert max(e.position_age_s for t, e, _ in log if t > 1.0) < 0.2
    assert max(e.heading_age_s for t, e, _ in log if t > 1.0) < 0.2


def test_learnt_quantities_are_estimate_fields() -> None:
    _, log = _drive(omega_odo=0.8, yaw_scale=0.72, duration_s=15.0)
    e = log[-1][1]
    # Fields of Estimate, whatever the estimator; the lever arm stays the true one (configured
    # right; a steady circle alone cannot tell it from a heading error, so it is not yet
    # "learnt": tests/estimation/test_fusion_learning.py drives real turns); the speed scale
    # stays 1 (odometry is right).
    assert not e.lever_arm_learnt and max(e.antenna_sigma_m) < 0.02
    assert math.hypot(e.antenna_m[0] - ANTENNA[0], e.antenna_m[1] - ANTENNA[1]) < 0.01
    assert abs(e.speed_scale - 1.0) < 0.01
    # In a steady turn the skid is seen all the time; its walk per metre driven (the ground may
    # change) keeps the spread at ~0.027 there.
    assert e.yaw_rate_scale_sigma < 0.03
    assert math.isfinite(e.gps_latency_s) and e.config_suspect == 0


def test_no_estimate_before_fix_and_heading() -> None:
    est = FusionEstimator()
    assert est.estimate(0.0).position_age_s == math.inf
    est.on_position(PositionMeasurement(0.0, 1.0, 2.0, 0.0, 0.0), 0.0)
    assert est.estimate(0.0).heading_age_s == math.inf
    est.on_heading(HeadingMeasurement(0.0, 0.5), 0.0)
    e = est.estimate(0.1)
    assert math.isfinite(e.position_age_s) and abs(e.heading_rad - 0.5) < 1e-9
