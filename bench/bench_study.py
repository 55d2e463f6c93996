"""`make bench`: issue 12's figures over 1000 draws of study-field.toml, per guidance law.

Every law drives the same draws (seed 12, docs/study.md); the ratios compare laws on them. The
route-time figure reruns default and the helmsman on the same draws with ideal sensors and a
perfect configuration ([sensors] and [errors] dropped: routes, starts and terrain stay the same).
ALTAR_STUDY_RUNS=N overrides the number of draws for a quick check.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from altar.study import STUDY_SEED
from altar.study.distribution import without
from altar.study.runner import (
    LocalBackend,
    default_jobs,
    load_distribution,
    plan,
    progress_bar,
    run_tasks,
    tasks_for,
)
from altar.study.summary import summarize
from bench.table import print_table

SEED = STUDY_SEED
RUNS = 1000
LAWS = ("default", "helmsman", "pure_pursuit", "stanley", "rpp")
BASELINES = ("helmsman", "pure_pursuit", "stanley", "rpp")


def _study(dist: Any, runs: int, laws: Sequence[str], label: str) -> dict[str, Any]:
    draws = plan(dist, runs, SEED)
    tasks = tasks_for(draws, laws)
    tick, close = progress_bar(len(tasks), label)
    try:
        rows = run_tasks(tasks, LocalBackend(default_jobs()), tick)
    finally:
        close()
    return dict(summarize(rows, runs, SEED, "study-field", laws)["controllers"])


def _q(c: Mapping[str, Any], metric: str, q: str) -> float | None:
    m = c["metrics"].get(metric)
    return None if m is None else m[q]


def _mm(v: float | None) -> str:
    return "null" if v is None else f"{v * 1000:.1f}"


def _ratio(a: float | None, b: float | None) -> str:
    if a is None or b is None or b == 0:
        return "n/a"
    return f"{a / b:.2f}×"


Row = tuple[
    str, str, str, Callable[[Mapping[str, Any]], str], Callable[[Mapping[str, Any]], bool | None]
]


def _no_must(c: Mapping[str, Any]) -> None:
    return None


def main() -> None:
    runs = int(os.environ.get("ALTAR_STUDY_RUNS", RUNS))
    dist = load_distribution(None)
    full = _study(dist, runs, LAWS, "study: field")
    ideal = _study(
        without(dist, "sensors", "errors"), runs, ("default", "helmsman"), "study: ideal"
    )

    def pct(n: int) -> str:
        return f"{100.0 * (runs - n) / runs:.1f} %"

    settled = "settled_max_xte_m"
    d_p90 = _q(full["default"], settled, "p90")
    helmsman_time = _q(ideal["helmsman"], "route_time_s", "p50")
    rows: list[Row] = [
        (
            "reached",
            "100 %",
            "100 %",
            lambda c: pct(c["not_reached"]),
            lambda c: not c["not_reached"],
        ),
        (
            "acquired (every segment)",
            "100 %",
            "100 %",
            lambda c: pct(c["not_acquired"]),
            lambda c: not c["not_acquired"],
        ),
        (
            "runs with reversals",
            "0",
            "0",
            lambda c: str(c["reversals"]),
            lambda c: not c["reversals"],
        ),
        (
            "limit cycles (settled max > 150 mm)",
            "0",
            "0",
            lambda c: str(c["limit_cycles"]),
            lambda c: not c["limit_cycles"],
        ),
        ("failsafe stops", "—", "0", lambda c: str(c["failsafe_stops"]), _no_must),
        (
            "p90 settled max xte (mm)",
            "≤ 55",
            "≤ 25",
            lambda c: _mm(_q(c, settled, "p90")),
            lambda c: _le(_q(c, settled, "p90"), 0.055),
        ),
        (
            "p99 settled max xte (mm)",
            "—",
            "≤ 55",
            lambda c: _mm(_q(c, settled, "p99")),
            _no_must,
        ),
        (
            "p90 acquire (m)",
            "≤ 6",
            "≤ 3",
            lambda c: _m(_q(c, "acquire_m", "p90")),
            lambda c: _le(_q(c, "acquire_m", "p90"), 6.0),
        ),
        (
            "p90 max xte after acquisition (mm)",
            "—",
            "≤ 55",
            lambda c: _mm(_q(c, "max_xte_m", "p90")),
            _no_must,
        ),
        (
            "p90 stop error (mm)",
            "≤ 20",
            "≤ 10",
            lambda c: _mm(_q(c, "stop_error_m", "p90")),
            lambda c: _le(_q(c, "stop_error_m", "p90"), 0.020),
        ),
        (
            "p90 settled max: this law / default",
            "> 1×",
            "≥ 3×",
            lambda c: _ratio(_q(c, settled, "p90"), d_p90),
            _no_must,
        ),
    ]
    header = ["figure", "must", "goal", *LAWS, "default meets must"]
    table = []
    for name, must, goal, show, meets in rows:
        table.append(
            [
                name,
                must,
                goal,
                *(show(full[law]) for law in LAWS),
                _verdict(meets(full["default"])),
            ]
        )
    beaten = all(
        (b := _q(full[law], settled, "p90")) is None or (d_p90 is not None and d_p90 < b)
        for law in BASELINES
    )
    table[-1][-1] = "yes" if beaten else "NO"
    time_ratio = _ratio(_q(ideal["default"], "route_time_s", "p50"), helmsman_time)
    within = time_ratio != "n/a" and float(time_ratio.rstrip("×")) <= 1.15
    table.append(
        [
            "median route time / helmsman's (ideal sensors)",
            "≤ 1.15×",
            "≤ 1.10×",
            time_ratio,
            "1.00×" if helmsman_time else "n/a",
            "—",
            "—",
            "—",
            "yes" if within else "NO",
        ]
    )
    print_table(
        f"Study: {runs} draws of study-field.toml at seed {SEED}, per law "
        "(p90 etc. over draws; a null — never settled or reached — ranks as +∞)",
        header,
        table,
    )


def _verdict(ok: bool | None) -> str:
    return "—" if ok is None else "yes" if ok else "NO"


def _le(v: float | None, bound: float) -> bool:
    return v is not None and v <= bound


def _m(v: float | None) -> str:
    return "null" if v is None else f"{v:.2f}"


if __name__ == "__main__":
    main()
