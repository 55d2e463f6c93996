"""The chain places fixes on the robot's clock before the estimator sees them, and reports it."""

from __future__ import annotations

import math

from altar.control.chain import MODE_MANUAL, OnboardChain
from altar.control.health import Suspect
from altar.estimation.clock import DAY_S
from altar.estimation.measurements import (
    Estimate,
    HeadingMeasurement,
    OdometryMeasurement,
    PositionMeasurement,
)
from altar.estimation.passthrough import PassthroughEstimator
from altar.guidance.helmsman import Helmsman
from altar.planning.route import Route

OFFSET_S = 3600.3
LATENCY_S = 0.08


class Recorder(PassthroughEstimator):
    """The pass-through, reporting a fixed latency and remembering the fix times it was given."""

    def __init__(self, latency_s: float) -> None:
        super().__init__(antenna_m=(-0.5, 0.3))
        self.latency_s = latency_s
        self.fix_times: list[float] = []

    def on_position(self, m: PositionMeasurement, t_arrival_s: float) -> None:
        self.fix_times.append(m.t_s)
        super().on_position(m, t_arrival_s)

    def estimate(self, t_s: float) -> Estimate:
        e = super().estimate(t_s)
        return Estimate(
            **{**{f: getattr(e, f) for f in e.__slots__}, "gps_latency_s": self.latency_s}
        )


def _drive(latency_s: float, seconds: float = 5.0) -> tuple[OnboardChain, Recorder, list[float]]:
    est = Recorder(latency_s)
    route = Route()
    route.add(0.0, 0.0)
    route.add(10.0, 0.0)
    chain = OnboardChain(Helmsman(), est, route)
    chain.set_mode(MODE_MANUAL)
    truth = []
    for k in range(int(seconds * 20)):
        t_gps = (DAY_S - 2.0 + k * 0.05) % DAY_S  # UTC of day, crossing midnight
        t_robot_fix = DAY_S - 2.0 + k * 0.05 + OFFSET_S
        jitter = 0.02 * ((k * 7) % 3) / 2.0
        arrival = t_robot_fix + LATENCY_S + jitter
        truth.append(t_robot_fix)
        chain.on_position(PositionMeasurement(t_gps, 0.0, 0.0, 0.0, 0.0), arrival)
        chain.on_heading(HeadingMeasurement(arrival, 0.0), arrival)
        chain.on_odometry(OdometryMeasurement(arrival, 0.0, 0.0), arrival)
        chain.step(arrival)
    return chain, est, truth


def test_fix_times_reach_the_estimator_on_the_robot_clock() -> None:
    chain, est, truth = _drive(LATENCY_S)
    # Every fix (including the first, before any envelope, and across midnight) lands within the
    # jitter of its true robot time; with the envelope found, within 1 ms.
    assert all(abs(m - t) <= 0.02 + 1e-9 for m, t in zip(est.fix_times, truth, strict=True))
    assert all(abs(m - t) <= 0.001 for m, t in zip(est.fix_times[3:], truth[3:], strict=True))
    out = chain.step(truth[-1] + LATENCY_S + 0.05)
    h = out.health
    assert h.clock_settled and abs(h.clock_offset_s - OFFSET_S) < 0.001
    # The last fix's own latency: the fixed part plus its jitter.
    assert LATENCY_S - 0.001 <= h.gps_latency_s <= LATENCY_S + 0.021
    assert (h.antenna_x_m, h.antenna_y_m) == (-0.5, 0.3)
    assert h.suspect is Suspect.NONE and not out.alerts


def test_offset_nan_until_settled_and_latency_nan_when_unknown() -> None:
    chain, _, _ = _drive(math.nan, seconds=1.0)
    h = chain.step(1e6).health
    assert not h.clock_settled and math.isnan(h.clock_offset_s)
    assert math.isnan(h.gps_latency_s)
