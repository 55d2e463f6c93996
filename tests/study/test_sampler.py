"""Draws: a pure function of (seed, i), inside the distribution's ranges, written as TOML that
reads back as the same draw and the same scenario."""

from __future__ import annotations

import itertools
import math
import tomllib
from functools import cache

from hypothesis import given, settings
from hypothesis import strategies as st

from altar.sim.scenario import parse_scenario
from altar.study.distribution import Distribution, parse_distribution, without
from altar.study.runner import load_distribution, plan
from altar.study.sampler import draw
from altar.study.tomlfile import dumps

SEEDS = st.integers(0, 2**63)
RUNS = st.integers(0, 10**6)
EPS = 1e-9


@cache
def field() -> Distribution:
    return load_distribution(None)


def _within(x: float, lo: float, hi: float) -> bool:
    return lo - EPS <= x <= hi + EPS


@settings(max_examples=60, deadline=None)
@given(SEEDS, RUNS)
def test_a_draw_is_a_pure_function_of_seed_and_index(seed, run):
    a = draw(field(), seed, run)
    assert draw(load_distribution(None), seed, run) == a  # a fresh parse, the same draw
    assert draw(field(), seed, run + 1) != a
    assert draw(field(), seed + 1, run) != a
    assert isinstance(a["seed"], int) and 0 <= a["seed"] < 2**31


@settings(max_examples=150, deadline=None)
@given(SEEDS, RUNS)
def test_draws_stay_in_the_public_distributions_ranges(seed, run):
    d = draw(field(), seed, run)
    wps = d["waypoints"]
    assert wps[0] == [0.0, 0.0] and 2 <= len(wps) <= 5  # 1 to 4 segments
    headings = []
    for (x0, y0), (x1, y1) in itertools.pairwise(wps):
        assert _within(math.hypot(x1 - x0, y1 - y0), 6.0, 40.0)
        headings.append(math.atan2(y1 - y0, x1 - x0))
    for h0, h1 in itertools.pairwise(headings):
        turn = abs(math.degrees(math.remainder(h1 - h0, 2 * math.pi)))
        assert _within(turn, 20.0, 170.0)
    # The start relative to the first segment at its first waypoint.
    ux, uy = math.cos(headings[0]), math.sin(headings[0])
    sx, sy = d["start"]["x"], d["start"]["y"]
    assert _within(sx * ux + sy * uy, -3.0, 2.0)  # along
    assert _within(-sx * uy + sy * ux, -3.0, 3.0)  # lateral, left positive
    assert -180.0 <= d["start"]["heading_deg"] < 180.0
    assert d["speed_scale"] in (1.0, 0.8, 0.5)
    assert d["duration_limit_s"] == 400
    s = d["sensors"]
    assert _within(s["gps_noise_m"], 0.005, 0.015)
    assert _within(s["rtk_base_m"], 100.0, 2000.0)
    assert _within(s["gps_antenna_m"][0], -0.7, 0.3) and _within(s["gps_antenna_m"][1], -0.4, 0.4)
    assert _within(s["gps_latency_s"], 0.0, 0.1)
    assert _within(s["gps_latency_jitter_s"], 0.0, 0.04)
    assert _within(s["gps_clock_offset_s"], -7200.0, 7200.0)
    assert _within(s["mag_noise_deg"], 0.2, 1.0) and _within(s["mag_bias_deg"], -3.0, 3.0)
    g = s["degauss"]
    assert _within(g["period_s"], 2.5, 4.0) and g["duration_s"] == 0.2
    assert _within(g["amplitude_deg"], 5.0, 12.0)
    v = d["vehicle"]
    assert _within(v["yaw_slip"], 0.0, 0.3) and _within(v["wheel_factor"], 1.261, 1.339)
    assert all(_within(c, -0.02, 0.02) for c in v["drift_mps"])
    for patch in v.get("yaw_slip_patches", []):
        (x0, y0), (x1, y1) = wps[0], wps[1]
        assert math.isclose(sum(patch["x"]) / 2, (x0 + x1) / 2, abs_tol=1e-9)
        assert math.isclose(sum(patch["y"]) / 2, (y0 + y1) / 2, abs_tol=1e-9)
        assert math.isclose(patch["x"][1] - patch["x"][0], 8.0)
        assert math.isclose(patch["y"][1] - patch["y"][0], 8.0)
        assert patch["yaw_slip"] == 0.5
    r = d["robot"]
    assert r["wheel_factor"] == 1.3  # the configured value, whatever the truth
    for axis in (0, 1):
        assert _within(r["gps_antenna_m"][axis] - s["gps_antenna_m"][axis], -0.02, 0.02)


def test_the_random_choices_all_happen_at_their_rates():
    draws = [draw(field(), 12, i) for i in range(500)]
    mud = sum("yaw_slip_patches" in d["vehicle"] for d in draws) / len(draws)
    assert 0.33 < mud < 0.47  # probability 0.4
    assert {len(d["waypoints"]) - 1 for d in draws} == {1, 2, 3, 4}
    offsets = [d["sensors"]["gps_clock_offset_s"] for d in draws]
    assert any(o == 0.0 for o in offsets)
    assert any(0 < abs(o) <= 3.0 for o in offsets) and any(abs(o) > 3.0 for o in offsets)
    lefts = rights = 0
    for d in draws:
        w = d["waypoints"]
        for a, b, c in zip(w, w[1:], w[2:], strict=False):
            cross = (b[0] - a[0]) * (c[1] - b[1]) - (b[1] - a[1]) * (c[0] - b[0])
            lefts += cross > 0
            rights += cross < 0
    assert lefts > 100 and rights > 100
    speeds = [d["speed_scale"] for d in draws]
    assert 0.4 < speeds.count(1.0) / len(speeds) < 0.6  # 1.0 is listed twice out of four


@settings(max_examples=40, deadline=None)
@given(SEEDS, RUNS)
def test_ideal_sensors_keep_routes_starts_and_terrain(seed, run):
    full = draw(field(), seed, run)
    ideal = draw(without(field(), "sensors", "errors"), seed, run)
    assert "sensors" not in ideal and "robot" not in ideal
    for key in ("waypoints", "start", "vehicle", "seed", "speed_scale"):
        assert ideal[key] == full[key]


@settings(max_examples=60, deadline=None)
@given(SEEDS, RUNS)
def test_a_draw_written_as_toml_reads_back_as_the_same_draw_and_scenario(seed, run):
    doc = draw(field(), seed, run)
    text = dumps(doc)
    assert tomllib.loads(text) == doc
    assert parse_scenario(tomllib.loads(text), "x") == parse_scenario(doc, "x")


_KEYS = st.text(min_size=1, max_size=8)
_SCALARS = (
    st.booleans()
    | st.integers(-(2**63), 2**63 - 1)
    | st.floats(allow_nan=False)
    | st.text(max_size=12)
)
_VALUES = st.recursive(
    _SCALARS,
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(_KEYS, inner, max_size=3),
    max_leaves=12,
)


@settings(max_examples=300, deadline=None)
@given(st.dictionaries(_KEYS, _VALUES, max_size=6))
def test_toml_writer_round_trips_any_plain_document(doc):
    assert tomllib.loads(dumps(doc)) == doc


def test_plan_checks_every_draw_against_the_scenario_contract():
    draws = plan(field(), 5, 12)
    assert [d.run for d in draws] == list(range(5))
    for d in draws:
        assert d.scenario.robot.wheel_factor == 1.3
        assert d.scenario.source.endswith(f"draw {d.run}")
        assert parse_scenario(tomllib.loads(d.text), "x").waypoints == d.scenario.waypoints


def test_draws_do_not_depend_on_key_order_or_on_other_keys():
    base = {
        "route": {"segments": {"integers": [1, 3]}, "length_m": 8.0, "turn_deg": 45.0},
        "scenario": {"origin": {"lat": 48.1, "lon": 11.5}, "speed_scale": {"uniform": [0.5, 1]}},
        "sensors": {"gps_noise_m": {"uniform": [0.0, 0.01]}, "mag_bias_deg": {"uniform": [-3, 3]}},
    }
    shuffled = {
        "sensors": {"mag_bias_deg": {"uniform": [-3, 3]}, "gps_noise_m": {"uniform": [0.0, 0.01]}},
        "scenario": {"speed_scale": {"uniform": [0.5, 1]}, "origin": {"lat": 48.1, "lon": 11.5}},
        "route": {"turn_deg": 45.0, "length_m": 8.0, "segments": {"integers": [1, 3]}},
    }
    more = {**base, "sensors": {**base["sensors"], "gps_latency_s": {"uniform": [0.0, 0.1]}}}
    a, b, c = (parse_distribution(d, "x", "x.toml") for d in (base, shuffled, more))
    for i in range(20):
        da, db, dc = draw(a, 3, i), draw(b, 3, i), draw(c, 3, i)
        assert db["sensors"] == da["sensors"] and db["waypoints"] == da["waypoints"]
        assert db["speed_scale"] == da["speed_scale"]
        assert {k: v for k, v in dc["sensors"].items() if k != "gps_latency_s"} == da["sensors"]
        assert tomllib.loads(dumps(da))["origin"] == {"lat": 48.1, "lon": 11.5}
