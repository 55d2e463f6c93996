"""The mission-run state machine of `altar mcc run` (pure: times are given)."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from altar.mission.run import MissionRun, Outcome, RunParams, format_duration, segment_lengths
from altar.protocol.codes import NO_SEGMENT, GuidanceFlag

ACTIVE = GuidanceFlag.ROUTE_ACTIVE | GuidanceFlag.HEADING_CALIBRATED
IDLE = GuidanceFlag.HEADING_CALIBRATED
P = RunParams((10.0, 30.0))  # 40 m in two segments


def test_finished_is_bit2_cleared_in_auto_then_standstill():
    r = MissionRun(P, 0.0)
    assert r.guidance(0.1, 1, ACTIVE, 0, 0.0, 10.0) is None
    assert r.guidance(5.0, 1, ACTIVE, 1, 0.0, 30.0) is None
    p = r.progress()
    assert (p.segment, p.segments, p.fraction) == (2, 2, 0.25)
    assert r.guidance(20.0, 1, IDLE, NO_SEGMENT, 0.0, 0.0) is None  # arrived, still rolling
    assert r.motion(20.1, 0.3, 0.0) is None
    assert r.motion(20.2, 0.01, 0.0) is None  # standstill starts
    assert r.motion(20.6, 0.0, 0.0) is None  # 0.4 s: not yet
    end = r.motion(20.75, 0.0, 0.0)
    assert end is not None and end.outcome is Outcome.FINISHED and end.code is None
    assert r.progress().fraction == 1.0
    assert "2 segments, 40.0 m in 0:21" in end.message


def test_eta_from_the_recent_rate():
    r = MissionRun(P, 0.0)
    r.guidance(0.0, 1, ACTIVE, 0, 0.0, 10.0)
    r.guidance(10.0, 1, ACTIVE, 1, 0.1, 20.0)  # 20 m in 10 s: 2 m/s, 20 m left
    p = r.progress()
    assert p.fraction == pytest.approx(0.5) and p.eta_s == pytest.approx(10.0)
    assert p.cross_track_m == pytest.approx(0.1)
    assert p.line() == "segment 2/2   50.0 %  ETA 0:10"


def test_failsafe_names_the_cause_sent_before_0x08():
    r = MissionRun(P, 0.0)
    r.guidance(0.1, 1, ACTIVE, 0, 0.0, 5.0)
    assert r.system_error(1.0, 0x04) is None  # RTK lost: the cause
    end = r.system_error(1.0, 0x08)
    assert end is not None and end.outcome is Outcome.FAILSAFE and end.code == 0x04
    assert "0x04 RTK lost" in end.message and "0x08 safety stop taken" in end.message
    assert "segment 1/2, 12.5%" in end.message
    # Later statuses change nothing.
    assert r.guidance(2.0, 1, IDLE, NO_SEGMENT, 0.0, 0.0) is end


def test_bit3_alone_is_a_failsafe_stop():
    r = MissionRun(P, 0.0)
    r.guidance(0.1, 1, ACTIVE, 0, 0.0, 5.0)
    end = r.guidance(0.2, 2, IDLE | GuidanceFlag.SAFETY_STOP, NO_SEGMENT, 0.0, 0.0)
    assert end is not None and end.outcome is Outcome.FAILSAFE and end.code == 0x08


def test_warnings_do_not_end_the_run():
    r = MissionRun(P, 0.0)
    r.guidance(0.1, 1, ACTIVE, 0, 0.0, 5.0)
    for code in (0x01, 0x0A, 0x0B, 0x0C):
        assert r.system_error(1.0, code) is None
    assert r.ending is None


def test_0x09_is_a_restart():
    r = MissionRun(P, 0.0)
    r.guidance(0.1, 1, ACTIVE, 0, 0.0, 5.0)
    end = r.system_error(3.0, 0x09)
    assert end is not None and end.outcome is Outcome.RESTARTED and end.code == 0x09
    assert "restarted" in end.message


def test_silence_and_a_closed_connection_are_a_lost_link():
    r = MissionRun(P, 0.0)
    r.guidance(0.1, 1, ACTIVE, 0, 0.0, 5.0)
    assert r.tick(3.0) is None
    end = r.tick(3.2)
    assert end is not None and end.outcome is Outcome.LINK_LOST and "3.1 s" in end.message
    r2 = MissionRun(P, 0.0)
    end = r2.connection_lost(1.0, "reset")
    assert end is not None and end.outcome is Outcome.LINK_LOST


def test_a_stale_manual_status_right_after_start_is_not_an_interruption():
    r = MissionRun(P, 0.0)
    assert r.guidance(0.2, 2, IDLE, NO_SEGMENT, 0.0, 0.0) is None  # sampled before Set mode
    r.guidance(0.3, 1, ACTIVE, 0, 0.0, 9.0)
    end = r.guidance(4.0, 2, IDLE, NO_SEGMENT, 0.0, 0.0)  # an Abort
    assert end is not None and end.outcome is Outcome.INTERRUPTED
    r2 = MissionRun(P, 0.0)
    end = r2.guidance(1.5, 2, IDLE, NO_SEGMENT, 0.0, 0.0)  # auto never took
    assert end is not None and end.outcome is Outcome.INTERRUPTED


def test_params_are_checked():
    with pytest.raises(ValueError, match="at least one segment"):
        RunParams(())
    with pytest.raises(ValueError, match="standstill_s"):
        RunParams((1.0,), standstill_s=0.0)
    assert segment_lengths([(0, 0), (3, 4), (3, 5)]) == (5.0, 1.0)
    assert format_duration(3725.4) == "1:02:05" and format_duration(59.6) == "1:00"


@given(
    st.lists(
        st.tuples(st.integers(0, 2), st.floats(-5.0, 40.0), st.booleans()),
        min_size=1,
        max_size=40,
    )
)
def test_progress_never_runs_backwards_and_stays_in_range(samples):
    lengths = (10.0, 20.0, 5.0)
    r = MissionRun(RunParams(lengths), 0.0)
    last = 0.0
    for k, (seg, dist, active) in enumerate(samples):
        flags = ACTIVE if active else IDLE
        r.guidance(0.1 * (k + 1), 1, flags, seg, 0.0, dist)
        p = r.progress()
        assert 0.0 <= p.fraction <= 1.0 and p.fraction >= last
        assert p.eta_s is None or p.eta_s >= 0.0
        last = p.fraction


def test_progress_prints_lines_or_a_bar():
    import io

    from altar.mission.run import Progress
    from altar.mission.runner import _Printer

    out = io.StringIO()
    lines = _Printer(out, bar=False, every_s=10.0)
    p = Progress(1, 3, 0.25, 10.0, 30.0, 0.05)
    lines.show(0.0, p)
    lines.show(1.0, p)  # same segment, too soon: nothing
    lines.show(2.0, Progress(2, 3, 0.5, 20.0, 20.0, 0.0))  # a new segment: a line
    lines.show(3.0, Progress(2, 3, 0.6, 24.0, 16.0, 0.0), final=True)
    assert out.getvalue().splitlines() == [
        "segment 1/3   25.0 %  ETA 0:30",
        "segment 2/3   50.0 %  ETA 0:20",
        "segment 2/3   60.0 %  ETA 0:16",
    ]
    out = io.StringIO()
    bar = _Printer(out, bar=True, every_s=10.0)
    bar.show(0.0, p)
    bar.close()
    assert "segment 1/3   25.0 %  ETA 0:30  xte +0.05 m |" in out.getvalue()
