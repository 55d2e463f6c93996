"""The sans-IO mission-control session: control rule, link loss, arming, due times."""

from __future__ import annotations

import itertools

import pytest
from hypothesis import given
from hypothesis import strategies as st

from altar.mission.session import DeadMan, MissionSession


def test_first_accepted_commanding_client_holds_control_and_a_rejected_one_takes_nothing():
    s = MissionSession()
    s.join("a", 0, 0.0)
    s.join("b", 0, 0.0)
    s.commanded("a", accepted=False)
    assert s.controller is None and s.may_command("b")
    s.commanded("b", accepted=True)
    assert s.holds_control("b") and not s.may_command("a") and s.may_command("b")
    s.commanded("a", accepted=True)  # a shell never gets here for a refused client
    assert s.holds_control("b")


def test_link_loss_counts_wall_seconds_from_the_controller_then_from_anyone_after_it_left():
    s = MissionSession(link_timeout_s=5.0)
    s.join("a", 0, 0.0)
    s.join("b", 0, 0.0)
    assert s.controller_silent_s(100.0) is None  # nobody took control
    s.commanded("a", accepted=True)
    s.heard("a", 1.0)
    s.heard("b", 3.0)  # another client does not keep the controller present
    assert s.controller_silent_s(4.0) == pytest.approx(3.0)
    assert s.check_link(5.9) is None
    s.leave("a")
    # a departed controller: any live client keeps Mission Control present
    assert s.controller_silent_s(4.0) == pytest.approx(1.0)
    s.heard("b", 7.0)
    assert s.check_link(11.0) is None
    assert s.check_link(12.5) == pytest.approx(5.5)
    assert s.controller is None and s.controller_silent_s(20.0) is None
    assert s.check_link(20.0) is None


def test_arming_is_a_session_state():
    s = MissionSession()
    assert not s.armed
    s.arm()
    assert s.armed
    s.disarm()
    assert not s.armed


def test_bad_timeout_and_period_are_refused():
    with pytest.raises(ValueError, match="link_timeout_s"):
        MissionSession(link_timeout_s=0.0)
    s = MissionSession()
    s.join("a", 0, 0.0)
    with pytest.raises(ValueError, match="period_ticks"):
        s.subscribe("a", "x", 0, 0)


@given(
    period=st.integers(1, 50),
    join_tick=st.integers(0, 100),
    sub_delay=st.integers(0, 100),
    span=st.integers(1, 400),
)
def test_a_stream_polled_every_tick_is_due_once_per_period_on_the_clients_grid(
    period, join_tick, sub_delay, span
):
    s = MissionSession()
    s.join("c", join_tick, 0.0)
    sub_tick = join_tick + sub_delay
    s.subscribe("c", "k", period, sub_tick)
    ticks = [t for t in range(sub_tick + 1, sub_tick + 1 + span) if s.due("c", t)]
    assert ticks[0] == sub_tick + 1  # the first sample at once
    origin = join_tick + 1
    assert all((t - origin) % period == 0 for t in ticks[1:])
    assert all(b - a <= period for a, b in itertools.pairwise(ticks))
    assert abs(len(ticks) - span / period) <= 2


@given(period=st.integers(1, 10), stall=st.integers(1, 200), burst=st.integers(1, 20))
def test_after_a_stall_a_stream_owes_at_most_max_burst_samples(period, stall, burst):
    s = MissionSession()
    s.join("c", 0, 0.0)
    s.subscribe("c", "k", period, 0)
    assert s.due("c", 1, burst) == [("k", 1)]
    due = s.due("c", 1 + stall, burst)
    owed = len(range(2, 2 + stall)) and sum(1 for t in range(2, 2 + stall) if (t - 1) % period == 0)
    if owed:
        assert due == [("k", min(owed, burst))]
    else:
        assert due == []


def test_a_departed_client_has_no_streams():
    s = MissionSession()
    s.join("c", 0, 0.0)
    s.subscribe("c", "k", 1, 0)
    s.leave("c")
    assert s.due("c", 5) == [] and not s.knows("c")


def test_the_dead_man_expires_once_after_its_wall_timeout():
    d = DeadMan(0.5)
    assert not d.expired(100.0) and not d.armed
    d.feed(10.0)
    assert d.armed and not d.expired(10.5)
    assert d.expired(10.51) and not d.armed and not d.expired(11.0)
    d.feed(12.0)
    d.clear()
    assert not d.expired(20.0)
    with pytest.raises(ValueError, match="dead-man"):
        DeadMan(0.0)
