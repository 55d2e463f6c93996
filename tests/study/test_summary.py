"""The report: counts by the contract's definitions, numpy percentiles with null as +inf."""

from __future__ import annotations

import json
import random

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from altar.study.summary import RunRow, percentiles, scenario_path, summarize, summary_json


def _m(**kw):
    base = {
        "max_xte_m": 0.05,
        "stop_error_m": 0.01,
        "wheel_reversals": 0,
        "route_time_s": 10.0,
        "reached": True,
        "settled_max_xte_m": 0.02,
        "safety_stop": False,
        "origin": {"lat": 57.0, "lon": 9.9},
        "segments": [{"segment": 0, "acquired": True}],
    }
    base.update(kw)
    return base


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-1e6, 1e6), min_size=1, max_size=40))
def test_percentiles_without_nulls_are_numpys_linear_ones(values):
    got = percentiles(values)
    want = np.percentile(np.array(values), [50, 90, 99, 100], method="linear")
    assert [got[k] for k in ("p50", "p90", "p99", "max")] == [float(x) for x in want]


@settings(max_examples=200, deadline=None)
@given(st.lists(st.one_of(st.none(), st.floats(0, 10)), min_size=1, max_size=40))
def test_a_null_ranks_as_infinity(values):
    got = percentiles(values)
    n = len(values)
    finite = sorted(v for v in values if v is not None)
    ranked = [*finite, *([None] * (n - len(finite)))]
    for name, q in (("p50", 50), ("p90", 90), ("p99", 99), ("max", 100)):
        h = (n - 1) * q / 100
        lo, hi = int(np.floor(h)), int(np.ceil(h))
        touches_null = ranked[lo] is None or (h > lo and ranked[hi] is None)
        if touches_null:
            assert got[name] is None
        else:
            assert got[name] is not None
            assert ranked[lo] - 1e-12 <= got[name] <= ranked[hi] + 1e-12


def test_percentiles_examples():
    assert percentiles([1.0, 2.0, 3.0, None]) == {"p50": 2.5, "p90": None, "p99": None, "max": None}
    assert percentiles([None]) == {"p50": None, "p90": None, "p99": None, "max": None}
    assert percentiles([3.0, 1.0, 2.0])["p50"] == 2.0


def test_counts_follow_the_contract():
    rows = [
        RunRow(0, "a", _m()),
        RunRow(1, "a", _m(reached=False, settled_max_xte_m=0.5)),  # not reached, no limit cycle
        RunRow(2, "a", _m(settled_max_xte_m=0.151)),  # limit cycle
        RunRow(3, "a", _m(settled_max_xte_m=0.15)),  # at the threshold: not one
        RunRow(4, "a", _m(segments=[{"acquired": True}, {"acquired": False}])),
        RunRow(5, "a", _m(wheel_reversals=2)),
        RunRow(6, "a", _m(safety_stop=True, reached=False)),
    ]
    s = summarize(rows, 7, 3, "d.toml", ["a"])
    assert list(s) == ["runs", "seed", "distribution", "controllers"]
    a = s["controllers"]["a"]
    assert list(a) == [
        "not_reached",
        "limit_cycles",
        "not_acquired",
        "reversals",
        "failsafe_stops",
        "metrics",
        "failing",
    ]
    assert (a["not_reached"], a["limit_cycles"], a["not_acquired"]) == (2, 1, 1)
    assert (a["reversals"], a["failsafe_stops"]) == (1, 1)
    assert [f["run"] for f in a["failing"]] == [1, 2, 4, 5, 6]
    assert a["failing"][0] == {"run": 1, "scenario": "scenarios/0001.toml"}
    # Every numeric, boolean or null top-level metric; not the nested ones.
    assert sorted(a["metrics"]) == [
        "max_xte_m",
        "reached",
        "route_time_s",
        "safety_stop",
        "settled_max_xte_m",
        "stop_error_m",
        "wheel_reversals",
    ]
    assert a["metrics"]["wheel_reversals"]["max"] == 2.0
    assert set(a["metrics"]["max_xte_m"]) == {"p50", "p90", "p99", "max"}


def test_summary_text_is_independent_of_row_order():
    rng = random.Random(4)
    rows = [
        RunRow(i, c, _m(max_xte_m=rng.random(), settled_max_xte_m=rng.choice([None, rng.random()])))
        for i in range(30)
        for c in ("x", "y")
    ]
    texts = set()
    for _ in range(5):
        rng.shuffle(rows)
        texts.add(summary_json(summarize(rows, 30, 1, "d", ["x", "y"])))
    assert len(texts) == 1
    text = texts.pop()
    assert text.endswith("}\n") and json.loads(text)["runs"] == 30


def test_scenario_paths_are_zero_padded_for_the_run_count():
    assert scenario_path(7, 100) == "scenarios/0007.toml"
    assert scenario_path(7, 20000) == "scenarios/00007.toml"
