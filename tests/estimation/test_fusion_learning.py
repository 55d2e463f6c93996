"""What the chain learns on a real robot's configuration and clock, through `altar sim`.

The world is the truth (antenna, wheel factor, latency, clock offset, jitter, steps); the chain is
built from `[robot]` only. The figures: the GPS latency within 10 ms, the lever arm within 5 mm
after a few turns, the wheel factor's error as the speed scale, the clock offset, and a suspect
configuration raising 0x0A once — never on a normal run.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from altar.control.chain import ChainOutput, OnboardChain
from altar.control.failsafe import StopReason
from altar.control.health import Suspect
from altar.sim.run import simulate
from altar.sim.scenario import parse_scenario

ROOT = Path(__file__).resolve().parents[2]
FIELD = (ROOT / "scenarios" / "seed-route-field.toml").read_text()
TRUE_ANTENNA = (-0.5, 0.3)  # the seed-route-field truth
CLOCK = "gps_latency_s = 0.1\ngps_latency_jitter_s = 0.04\ngps_clock_offset_s = 3600.3\n"


@dataclass
class Run:
    outputs: list[ChainOutput] = field(default_factory=list)
    chain: OnboardChain | None = None
    stop_reason: StopReason | None = None
    finished: bool = False


def _run(sensors_extra: str = "", robot: str = "", base: str = FIELD) -> Run:
    text = base
    if sensors_extra:
        text = text.replace("gps_latency_s = 0.05\n", sensors_extra)
    if robot:
        text += "\n[robot]\n" + robot
    sc = parse_scenario(tomllib.loads(text))
    run = Run()
    original_step = OnboardChain.step

    def recording_step(self: OnboardChain, t_s: float) -> ChainOutput:
        out = original_step(self, t_s)
        run.chain = self
        run.outputs.append(out)
        return out

    OnboardChain.step = recording_step  # type: ignore[method-assign]
    try:
        r = simulate(sc, "default")
    finally:
        OnboardChain.step = original_step  # type: ignore[method-assign]
    run.stop_reason = r.stop_reason
    run.finished = r.route_finished_s is not None
    return run


@pytest.fixture(scope="module")
def clock_and_antenna() -> Run:
    # Fix times 0.1 s late plus up to 0.04 s of jitter, the robot's clock an hour off, and the
    # antenna configured 2 cm off in both axes.
    return _run(CLOCK, "gps_antenna_m = [-0.48, 0.32]\n")


def test_latency_learnt_within_10ms(clock_and_antenna: Run) -> None:
    run = clock_and_antenna
    assert run.finished and run.stop_reason is None
    late = [o for o in run.outputs if o.t_s - run.outputs[0].t_s > 10.0]
    assert max(abs(o.estimate.gps_latency_s - 0.1) for o in late) < 0.010
    # Diagnostics: each fix's own latency (fixed part + its jitter) is within [0.1, 0.14] s.
    lat = [o.health.gps_latency_s for o in late]
    assert min(lat) > 0.1 - 0.010 and max(lat) < 0.14 + 0.010


def test_clock_offset_reported_once_settled(clock_and_antenna: Run) -> None:
    run = clock_and_antenna
    first = run.outputs[0]
    assert math.isnan(first.health.clock_offset_s) and not first.health.clock_settled
    settled = [o for o in run.outputs if o.health.clock_settled]
    assert settled and settled[0].t_s - first.t_s <= 4.0
    # Offset + latency is all the arrivals show; with the latency learnt the offset is right.
    late = [o for o in settled if o.t_s - first.t_s > 10.0]
    assert max(abs(o.health.clock_offset_s - 3600.3) for o in late) < 0.010


def test_lever_arm_learnt_within_5mm_after_turns(clock_and_antenna: Run) -> None:
    run = clock_and_antenna
    first = run.outputs[0].health
    assert (first.antenna_x_m, first.antenna_y_m) == (-0.48, 0.32)  # configured, to start
    assert not first.lever_arm_learnt
    last = run.outputs[-1]
    assert last.health.lever_arm_learnt and last.estimate.lever_arm_learnt
    learnt = [o for o in run.outputs if o.health.lever_arm_learnt]
    # Learnt after the first turns (within the first three quarters of the route, whose five
    # corners are spread over it), and from then on within 5 mm.
    assert learnt[0].t_s - run.outputs[0].t_s < 0.75 * (run.outputs[-1].t_s - run.outputs[0].t_s)
    for o in learnt:
        ax, ay = o.estimate.antenna_m
        assert math.hypot(ax - TRUE_ANTENNA[0], ay - TRUE_ANTENNA[1]) < 0.005
        assert (o.health.antenna_x_m, o.health.antenna_y_m) == (ax, ay)
    assert last.health.suspect is Suspect.NONE


def test_wheel_factor_error_learnt_as_speed_scale() -> None:
    # Configured 1.3 × 1.03: the odometry overstates the speed by 3 %.
    run = _run(robot="wheel_factor = 1.339\n")
    assert run.finished and run.stop_reason is None
    last = run.outputs[-1]
    assert abs(last.estimate.speed_scale - 1.3 / 1.339) < 0.005
    assert last.health.speed_scale == last.estimate.speed_scale
    # The skid is learnt too: true yaw rate ÷ odometry's (1 − 0.25, through the same factor).
    assert abs(last.health.yaw_rate_scale - 0.75 * 1.3 / 1.339) < 0.02
    # Learnt with confidence in the turns; on the straight after the last one its spread grows
    # again (the ground may change, and no yaw rate shows the skid there), honestly.
    last_turn = [o for o in run.outputs if abs(o.omega_radps) > 0.3][-1]
    assert last_turn.estimate.yaw_rate_scale_sigma < 0.03
    assert last.estimate.yaw_rate_scale_sigma > last_turn.estimate.yaw_rate_scale_sigma
    assert last.health.suspect is Suspect.NONE


def test_clock_steps_relock_without_stopping() -> None:
    steps = CLOCK + "gps_clock_steps = [[3615.0, 0.8], [3628.0, -0.5]]\n"
    run = _run(steps)
    assert run.finished and run.stop_reason is None
    assert run.chain is not None and run.chain.clock.relocks == 2
    offsets = [o.health.clock_offset_s for o in run.outputs if o.health.clock_settled]
    # Before, between and after the steps: 3600.3, 3601.1, 3600.6.
    for want in (3600.3, 3601.1, 3600.6):
        assert any(abs(x - want) < 0.010 for x in offsets), want
    assert all(min(abs(x - w) for w in (3600.3, 3601.1, 3600.6)) < 0.010 for x in offsets)
    # The position is never lost for long: fixes are only dropped while the step is unresolved.
    assert max(o.estimate.position_age_s for o in run.outputs[40:]) < 1.5


@pytest.mark.parametrize(
    ("sensors", "robot"),
    [
        ("gps_latency_s = 0.05\n", ""),  # seed-route-field's disturbances as they are
        (CLOCK, "gps_antenna_m = [-0.52, 0.28]\nwheel_factor = 1.261\n"),  # a real configuration
    ],
)
def test_no_suspect_on_normal_runs(sensors: str, robot: str) -> None:
    run = _run(sensors, robot)
    assert run.finished and run.stop_reason is None
    assert all(o.health.suspect is Suspect.NONE for o in run.outputs)
    assert not any(StopReason.CONFIG_SUSPECT in o.alerts for o in run.outputs)


def test_no_suspect_with_ideal_sensors() -> None:
    ideal = "waypoints = [[0, 0], [20, 0], [20, 20], [5, 5], [0, 20], [0, 0]]\n"
    run = _run(base=ideal)
    assert run.finished and run.stop_reason is None
    assert all(o.health.suspect is Suspect.NONE for o in run.outputs)


@pytest.mark.parametrize(
    ("sensors", "robot", "suspect"),
    [
        ("", "gps_antenna_m = [-0.2, 0.3]\n", Suspect.ANTENNA_POSITION),  # antenna 30 cm off
        ("", "wheel_factor = 1.56\n", Suspect.WHEEL_FACTOR),  # wheel factor 20 % off
        ("gps_latency_s = 0.3\n", "", Suspect.CLOCK_LATENCY),  # 3 × a serial receiver's latency
    ],
)
def test_misconfiguration_raises_0x0a_once_and_keeps_driving(
    sensors: str, robot: str, suspect: Suspect
) -> None:
    run = _run(sensors, robot=robot)
    # An alert, not a stop: the route is still driven to its end, and never as 0x05.
    assert run.finished and run.stop_reason is None
    raised = [o for o in run.outputs if StopReason.CONFIG_SUSPECT in o.alerts]
    assert len(raised) == 1
    assert raised[0].health.suspect is suspect
    assert raised[0].stop_reason is None
    assert not any(StopReason.HEADING_LOST in o.alerts for o in run.outputs)
    assert run.outputs[-1].health.suspect is suspect
    assert run.outputs[-1].health.configuration_suspect


def test_compass_miscalibration_is_suspect() -> None:
    # A compass 25° off (a calibration gone wrong): the bias is learnt from the GPS course, and
    # named, while the route is driven on the GPS heading.
    run = _run(base=FIELD.replace("mag_bias_deg = 2.0", "mag_bias_deg = 25.0"))
    assert run.finished and run.stop_reason is None
    assert run.outputs[-1].health.suspect is Suspect.COMPASS_CALIBRATION
