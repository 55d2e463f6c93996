"""The kept robot state's format (altar.mission.state): round trip, and every truncation or
garbling refused, never taken for a route."""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from altar.mission.state import Geofence, RobotState, StateError, dump_state, parse_state

lat = st.floats(-90, 90, allow_nan=False)
lon = st.floats(-180, 180, allow_nan=False)
point = st.tuples(lat, lon)


@st.composite
def states(draw: st.DrawFn) -> RobotState:
    route = tuple(draw(st.lists(point, max_size=10)))
    cursor = draw(st.integers(0, max(len(route) - 1, 0)))
    fence = draw(st.none() | st.lists(point, min_size=3, max_size=5))
    names = draw(st.lists(st.text("ABCDEFGHIJ_", min_size=1, max_size=16), unique=True, max_size=4))
    values = [draw(st.floats(-1e6, 1e6, allow_nan=False)) for _ in names]
    return RobotState(
        origin=draw(st.none() | point),
        route=route,
        cursor=cursor,
        geofence=None if fence is None else Geofence(tuple(fence), draw(st.text(max_size=20))),
        parameters=tuple(zip(names, values, strict=True)),
    )


@settings(deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(states())
def test_round_trip(state):
    assert parse_state(dump_state(state)) == state


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(states(), st.data())
def test_every_truncation_is_refused(state, data):
    text = dump_state(state)
    cut = data.draw(st.integers(0, len(text) - 2))
    with pytest.raises(StateError):
        parse_state(text[:cut])


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(states(), st.data())
def test_a_changed_character_is_refused_or_harmless(state, data):
    text = dump_state(state)
    i = data.draw(st.integers(0, len(text) - 1))
    c = data.draw(st.characters(codec="ascii"))
    garbled = text[:i] + c + text[i + 1 :]
    try:
        got = parse_state(garbled)
    except StateError:
        return
    # Only layout may change unnoticed (whitespace, an equivalent number spelling): never content.
    assert got == state


def test_named_problems():
    good = dump_state(RobotState(origin=(57.0, 9.9), route=((57.0, 9.9), (57.001, 9.9))))
    with pytest.raises(StateError, match="checksum"):
        parse_state(good.replace("57.001", "57.002"))
    with pytest.raises(StateError, match="truncated or garbled"):
        parse_state(good[:-20])
    with pytest.raises(StateError, match="format"):
        parse_state('{"format": "something else"}')
    with pytest.raises(StateError, match="cursor"):
        RobotState(route=((57.0, 9.9),), cursor=1)
    with pytest.raises(StateError, match="latitude"):
        RobotState(origin=(91.0, 0.0))
    with pytest.raises(StateError, match="3 vertices"):
        Geofence(((1.0, 1.0), (2.0, 2.0)))
