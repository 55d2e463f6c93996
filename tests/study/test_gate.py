"""Issue 12's `make test` gate: the first 30 draws of the public distribution at the documented
seed (docs/study.md, docs/precision.md), driven by `default`: every route reached, every segment
acquired, no limit cycle. The 1000-draw figures are `make bench`'s (bench/bench_study.py)."""

from __future__ import annotations

from altar.study import STUDY_SEED
from altar.study.runner import (
    LocalBackend,
    default_jobs,
    load_distribution,
    plan,
    run_tasks,
    tasks_for,
)
from altar.study.summary import summarize

GATE_SEED = STUDY_SEED
GATE_RUNS = 30


def test_default_joins_and_holds_the_first_30_field_draws():
    draws = plan(load_distribution(None), GATE_RUNS, GATE_SEED)
    rows = run_tasks(tasks_for(draws, ["default"]), LocalBackend(min(2, default_jobs())))
    s = summarize(rows, GATE_RUNS, GATE_SEED, "study-field", ["default"])["controllers"]["default"]
    report = (
        f"not reached {s['not_reached']}, not acquired {s['not_acquired']}, "
        f"limit cycles {s['limit_cycles']}, failing draws {[f['run'] for f in s['failing']]} "
        f"(replay: altar study --runs {GATE_RUNS} --seed {GATE_SEED} --out DIR, then "
        "altar sim --scenario DIR/scenarios/NNNN.toml --controller default)"
    )
    assert s["not_reached"] == 0, report
    assert s["not_acquired"] == 0, report
    assert s["limit_cycles"] == 0, report
