"""The study report (simulation.md, "Studies"): counts, percentiles and failing draws.

Pure and order-independent: rows are sorted before anything is computed and the JSON text has a
fixed layout, so `summary.json` is byte-identical whatever the number of workers or the backend.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

#: A limit cycle: the route reached but the settled cross-track error above this (simulation.md).
LIMIT_CYCLE_M = 0.15
PERCENTILES = (("p50", 50.0), ("p90", 90.0), ("p99", 99.0), ("max", 100.0))
#: What a null is ranked as; the largest float, so numpy's interpolation stays finite next to it
#: and any percentile that touches it is recognisable (it exceeds every real value).
_NULL = float(np.finfo(np.float64).max)


@dataclass(frozen=True, slots=True)
class RunRow:
    run: int
    controller: str
    metrics: Mapping[str, Any]  # the object `altar sim --json` prints


@dataclass(frozen=True, slots=True)
class Verdict:
    not_reached: bool
    limit_cycle: bool
    not_acquired: bool
    reversal: bool
    failsafe_stop: bool

    @property
    def failing(self) -> bool:
        return (
            self.not_reached
            or self.limit_cycle
            or self.not_acquired
            or self.reversal
            or self.failsafe_stop
        )


def verdict(m: Mapping[str, Any]) -> Verdict:
    settled = m.get("settled_max_xte_m")
    reached = bool(m.get("reached"))
    return Verdict(
        not_reached=not reached,
        limit_cycle=reached and settled is not None and settled > LIMIT_CYCLE_M,
        not_acquired=any(
            not s.get("acquired") and not s.get("skipped") for s in m.get("segments", [])
        ),
        reversal=(m.get("wheel_reversals") or 0) >= 1,
        failsafe_stop=bool(m.get("safety_stop")),
    )


def scenario_path(run: int, runs: int) -> str:
    """The draw's file, relative to the --out directory."""
    return f"scenarios/{run:0{max(4, len(str(runs - 1)))}d}.toml"


def metric_keys(rows: Sequence[RunRow]) -> list[str]:
    """The top-level metrics with a numeric, boolean or null value in every run, sorted."""
    keys: set[str] = set()
    rejected: set[str] = set()
    for row in rows:
        for k, v in row.metrics.items():
            if v is None or isinstance(v, bool | int | float):
                keys.add(k)
            else:
                rejected.add(k)
    return sorted(keys - rejected)


def percentiles(values: Sequence[float | None]) -> dict[str, float | None]:
    """numpy linear percentiles with a null ranked as +∞ (a percentile landing on one is null)."""
    if not values:
        return {name: None for name, _ in PERCENTILES}
    finite = [float(v) for v in values if v is not None]
    top = max(finite, default=-math.inf)
    arr = np.array([_NULL if v is None else float(v) for v in values], dtype=np.float64)
    got = np.percentile(arr, [q for _, q in PERCENTILES], method="linear")
    return {
        name: (None if float(x) > top else float(x))
        for (name, _), x in zip(PERCENTILES, got, strict=True)
    }


def _number(v: Any) -> float | None:
    if v is None:
        return None
    return float(v)  # bool → 0/1: the p99 of a flag tells whether ≥ 1 % of the runs raised it


def summarize(
    rows: Sequence[RunRow],
    runs: int,
    seed: int,
    distribution: str,
    controllers: Sequence[str],
) -> dict[str, Any]:
    """The summary object of `--json` and summary.json."""
    ordered = sorted(rows, key=lambda r: (r.run, r.controller))
    keys = metric_keys(ordered)
    out: dict[str, Any] = {}
    for name in controllers:
        mine = [r for r in ordered if r.controller == name]
        verdicts = [verdict(r.metrics) for r in mine]
        out[name] = {
            "not_reached": sum(v.not_reached for v in verdicts),
            "limit_cycles": sum(v.limit_cycle for v in verdicts),
            "not_acquired": sum(v.not_acquired for v in verdicts),
            "reversals": sum(v.reversal for v in verdicts),
            "failsafe_stops": sum(v.failsafe_stop for v in verdicts),
            "metrics": {k: percentiles([_number(r.metrics.get(k)) for r in mine]) for k in keys},
            "failing": [
                {"run": r.run, "scenario": scenario_path(r.run, runs)}
                for r, v in zip(mine, verdicts, strict=True)
                if v.failing
            ],
        }
    return {"runs": runs, "seed": seed, "distribution": distribution, "controllers": out}


def summary_json(summary: Mapping[str, Any]) -> str:
    """The fixed text form: two-space indent, keys in the order built, a final newline."""
    return json.dumps(summary, indent=2, allow_nan=False) + "\n"
