"""The GPS clock tracker: any offset, jitter, the midnight wrap and clock steps."""

from __future__ import annotations

import math
import random

from hypothesis import given, settings
from hypothesis import strategies as st

from altar.estimation.clock import DAY_S, ClockTracker, wrap_day

RATE_HZ = 20.0


def _run(
    offset_s: float,
    latency_s: float,
    jitter_s: float,
    *,
    step: tuple[float, float] | None = None,
    t0_gps_s: float = 1000.0,
    duration_s: float = 30.0,
    seconds_of_day: bool = True,
    seed: int = 0,
    latency_est_s: float | None = None,
) -> list[tuple[float, float, bool, bool, float]]:
    """Fixes at RATE_HZ: (true robot time of the fix, mapped time, consistent, settled, unstepped
    robot time: GPS time + offset).

    The robot clock = GPS time + offset (+ the step after its robot time); each fix arrives
    latency + uniform [0, jitter] later, in order (FIFO).
    """
    rng = random.Random(seed)
    tracker = ClockTracker()
    out = []
    last_arrival = -math.inf
    lat_est = latency_s if latency_est_s is None else latency_est_s
    for k in range(int(duration_s * RATE_HZ)):
        t_true = t0_gps_s + k / RATE_HZ  # GPS time of the fix
        # FIFO in true time; the arrival is stamped by the robot clock of that moment, which
        # is also the clock the fix's robot time is wanted in.
        arrival_true = max(last_arrival, t_true + latency_s + rng.uniform(0.0, jitter_s))
        last_arrival = arrival_true
        clock = offset_s
        if step is not None and arrival_true + offset_s >= step[0]:
            clock += step[1]
        t_fix_robot = t_true + clock
        arrival = arrival_true + clock
        t_gps = t_true % DAY_S if seconds_of_day else t_true
        ok = tracker.observe(t_gps, arrival)
        mapped = tracker.to_robot(t_gps, arrival, lat_est)
        out.append((t_fix_robot, mapped, ok, tracker.settled, t_true + offset_s))
    return out


def test_wrap_day() -> None:
    assert wrap_day(86399.0) == -1.0
    assert wrap_day(-86399.5) == 0.5
    assert wrap_day(43200.0) == -43200.0
    assert abs(wrap_day(7200.7) - 7200.7) < 1e-9


def test_midnight_wrap_with_large_offset() -> None:
    # GPS seconds of day cross midnight 10 s in; the robot clock is 2 h ahead.
    run = _run(7200.7, 0.05, 0.04, t0_gps_s=DAY_S - 10.0)
    settled = [(t, m) for t, m, ok, s, _ in run if s]
    assert len(settled) > 0.8 * len(run)
    assert max(abs(m - t) for t, m in settled) <= 0.005


@settings(max_examples=60, deadline=None, derandomize=True)
@given(
    offset=st.one_of(
        st.sampled_from([0.03, -2.5, 7200.7, -7200.7, 3600.3]),
        st.floats(-43000.0, 43000.0),
    ),
    latency=st.floats(0.0, 0.15),
    jitter=st.floats(0.0, 0.04),
    t0=st.floats(0.0, DAY_S),
    seed=st.integers(0, 10_000),
)
def test_mapped_time_within_5ms_after_settling(
    offset: float, latency: float, jitter: float, t0: float, seed: int
) -> None:
    run = _run(offset, latency, jitter, t0_gps_s=t0, duration_s=12.0, seed=seed)
    settled = [(t, m, ok) for t, m, ok, s, _ in run if s]
    assert settled, "never settled"
    # The first settled fix is no later than 3.5 s in (settle_s 3 s).
    first = next(i for i, (_, _, _, s, _) in enumerate(run) if s)
    assert first <= 3.5 * RATE_HZ
    assert all(ok for _, _, ok in settled)
    assert max(abs(m - t) for t, m, _ in settled) <= 0.005


@settings(max_examples=40, deadline=None, derandomize=True)
@given(
    offset=st.floats(-8000.0, 8000.0),
    latency=st.floats(0.0, 0.12),
    jitter=st.floats(0.0, 0.04),
    step=st.one_of(st.floats(0.1, 3.0), st.floats(-3.0, -0.1)),
    seed=st.integers(0, 10_000),
    lat_err=st.floats(-0.02, 0.02),
)
def test_clock_step_relocks_within_two_seconds(
    offset: float, latency: float, jitter: float, step: float, seed: int, lat_err: float
) -> None:
    t_step = 1000.0 + offset + 8.0  # robot time of the step: 8 s into the run
    run = _run(
        offset,
        latency,
        jitter,
        step=(t_step, step),
        duration_s=16.0,
        seed=seed,
        latency_est_s=latency + lat_err,
    )
    # Before the step and from 2 s after it, every consistent fix maps within latency error + 5 ms.
    for t, m, ok, settled, unstepped in run:
        before = unstepped < t_step - 0.2
        after = unstepped >= t_step + 2.0
        if ok and settled and (before or after):
            assert abs(m - t) <= abs(lat_err) + 0.005, (t - t_step, m - t)
        if after:
            assert ok
    # Fixes around the step are either mapped right (to within the jitter) or marked untrusted.
    for t, m, ok, _, _ in run:
        if ok:
            assert abs(m - t) <= abs(lat_err) + 0.045


def test_settles_again_after_a_step() -> None:
    run = _run(3600.3, 0.1, 0.04, step=(1000.0 + 3600.3 + 10.0, 0.8), duration_s=20.0)
    after = [(u, s) for _, _, _, s, u in run if u > 1000.0 + 3600.3 + 10.0]
    # Unsettled for a moment, then settled again within 4 s (1 s to re-lock + 3 s to settle).
    assert not all(s for _, s in after)
    assert all(s for u, s in after if u > 1000.0 + 3600.3 + 14.0)


def test_offset_reported_once_settled() -> None:
    tracker = ClockTracker()
    assert math.isnan(tracker.offset_s(0.1))
    assert tracker.to_robot(5.0, 3605.4, 0.1) == 3605.4 - 0.1
    rng = random.Random(3)
    for k in range(200):
        t = 5.0 + k * 0.05
        tracker.observe(t, t + 3600.3 + 0.1 + rng.uniform(0.0, 0.04))
    assert tracker.settled
    assert abs(tracker.offset_s(0.1) - 3600.3) < 0.003
    assert abs(tracker.envelope_s - 3600.4) < 0.003
