"""`altar study --out DIR`: the draws, runs.csv, summary.json and the CDF plot."""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from altar.study.runner import Draw
from altar.study.summary import LIMIT_CYCLE_M, RunRow, scenario_path, summary_json

#: The r.1 band (m), marked on the CDF next to the limit-cycle threshold.
R1_BAND_M = 0.055
CDF_METRIC = "settled_max_xte_m"


def csv_columns(rows: Sequence[RunRow]) -> list[str]:
    """run, controller, scenario, then every metric key in the order `altar sim --json` has."""
    keys: dict[str, None] = {}
    for r in rows:
        keys.update(dict.fromkeys(r.metrics))
    return ["run", "controller", "scenario", *keys]


def _cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int | float):
        return repr(v)
    return json.dumps(v, separators=(",", ":"))  # segments, origin: the JSON of `altar sim`


def write_outputs(
    out: Path,
    draws: Sequence[Draw],
    rows: Sequence[RunRow],
    summary: Mapping[str, Any],
    controllers: Sequence[str],
) -> None:
    runs = len(draws)
    (out / "scenarios").mkdir(parents=True, exist_ok=True)
    for d in draws:
        (out / scenario_path(d.run, runs)).write_text(d.text, encoding="utf-8")
    columns = csv_columns(rows)
    with (out / "runs.csv").open("w", encoding="utf-8", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(columns)
        for r in rows:
            cells = [str(r.run), r.controller, scenario_path(r.run, runs)]
            w.writerow(cells + [_cell(r.metrics.get(k)) for k in columns[3:]])
    (out / "summary.json").write_text(summary_json(summary), encoding="utf-8")
    write_cdf(out / "cdf.png", rows, controllers)


def write_cdf(path: Path, rows: Sequence[RunRow], controllers: Sequence[str]) -> None:
    """The CDF of settled max cross-track error per controller; a null (never settled) counts
    as +∞, so a curve that ends below 1 shows the share of runs that never settled."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FuncFormatter

    fig, ax = plt.subplots(figsize=(8, 5))
    for name in controllers:
        values = [r.metrics.get(CDF_METRIC) for r in rows if r.controller == name]
        n = len(values)
        finite = sorted(1000.0 * float(v) for v in values if v is not None)
        if not n:
            continue
        ys = [(k + 1) / n for k in range(len(finite))]
        never = n - len(finite)
        label = f"{name} (never settled: {never})" if never else name
        if finite:  # from 0 at the smallest value, so the first step shows
            ax.step([finite[0], *finite], [0.0, *ys], where="post", label=label)
        else:
            ax.plot([], [], label=label)
    ax.axvline(R1_BAND_M * 1000, color="grey", linestyle="--", linewidth=1)
    ax.axvline(LIMIT_CYCLE_M * 1000, color="red", linestyle=":", linewidth=1)
    ax.text(R1_BAND_M * 1000, 0.02, " r.1 band", color="grey")
    ax.text(LIMIT_CYCLE_M * 1000, 0.02, " limit cycle", color="red")
    ax.set_xscale("log")
    ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _pos: f"{v:g}"))
    ax.xaxis.set_minor_formatter(FuncFormatter(_minor_label))
    ax.set_xlabel("settled max |cross-track error| (mm, log scale)")
    ax.set_ylabel("fraction of runs")
    ax.set_ylim(0.0, 1.02)
    runs = len({r.run for r in rows})
    ax.set_title(f"Settled max cross-track error over {runs} draws")
    ax.grid(True, which="both", alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _minor_label(v: float, _pos: int) -> str:
    """Plain millimetres at 2× and 5× each decade only, so the labels never collide."""
    if v <= 0:
        return ""
    mantissa = v / 10 ** math.floor(math.log10(v) + 1e-9)
    return f"{v:g}" if round(mantissa, 6) in (2.0, 5.0) else ""
