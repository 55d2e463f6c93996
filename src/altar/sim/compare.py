"""The controller comparison behind `altar bench controllers` and `make bench`.

Every row runs through the same world and the same onboard chain (limiters, failsafes); the
baselines and the default are fed the same fusion estimate, so the table compares guidance laws.
The helmsman runs on the worksheets' own pass-through chain, as published, and `default-raw`
shows the default law on the same raw measurements: what the estimator buys.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from altar.sim.metrics import Scoring, score
from altar.sim.run import SimResult, simulate
from altar.sim.scenario import Scenario, SensorSettings, VehicleSettings

#: (row label, controller name, estimator name).
ROWS: tuple[tuple[str, str, str], ...] = (
    ("helmsman", "helmsman", "passthrough"),
    ("pure_pursuit", "pure_pursuit", "fusion"),
    ("stanley", "stanley", "fusion"),
    ("rpp", "rpp", "fusion"),
    ("default-raw", "default", "passthrough"),
    ("default", "default", "fusion"),
)

HEADER = (
    "scenario",
    "controller",
    "max xte mm",
    "RMS mm",
    "overshoot mm",
    "stop mm",
    "reversals",
    "reverse s",
    "time s",
    "× helmsman",
    "reached",
)


@dataclass(frozen=True, slots=True)
class Row:
    scenario: str
    label: str
    metrics: dict[str, Any]
    time_ratio: float | None
    result: SimResult
    scoring: Scoring


def clean(scenario: Scenario) -> Scenario:
    """The same route without [sensors] and [vehicle]: the reference for the time ratio."""
    return dataclasses.replace(scenario, sensors=SensorSettings(), vehicle=VehicleSettings())


def run_row(scenario: Scenario, controller: str, estimator: str) -> tuple[SimResult, Scoring]:
    result = simulate(scenario, controller, estimator=estimator)
    return result, score(result.trajectory, scenario.waypoints, scenario.duration_limit_s)


def compare(scenarios: list[Scenario], rows: tuple[tuple[str, str, str], ...] = ROWS) -> list[Row]:
    out: list[Row] = []
    for sc in scenarios:
        ref_sc = clean(sc)
        ref = run_row(ref_sc, "helmsman", "passthrough")[1].metrics["route_time_s"]
        for label, controller, estimator in rows:
            result, scoring = run_row(sc, controller, estimator)
            m = scoring.metrics
            t = m["route_time_s"]
            ratio = t / ref if (t is not None and ref) else None
            out.append(Row(sc.name, label, m, ratio, result, scoring))
    return out


def _mm(x: float | None) -> str:
    return "-" if x is None else f"{x * 1000:.1f}"


def table_rows(rows: list[Row]) -> list[list[object]]:
    cells: list[list[object]] = []
    for r in rows:
        m = r.metrics
        cells.append(
            [
                r.scenario,
                r.label,
                _mm(m["max_xte_m"]),
                _mm(m["rms_xte_m"]),
                _mm(m["max_overshoot_m"]),
                _mm(m["stop_error_m"]),
                m["wheel_reversals"],
                f"{m['reverse_s']:.2f}",
                "-" if m["route_time_s"] is None else f"{m['route_time_s']:.2f}",
                "-" if r.time_ratio is None else f"{r.time_ratio:.3f}",
                "yes" if m["reached"] else "NO",
            ]
        )
    return cells


def format_table(rows: list[Row]) -> str:
    """A Markdown table (docs/precision.md prints the same)."""
    cells = [list(HEADER)] + [[str(c) for c in row] for row in table_rows(rows)]
    widths = [max(len(r[i]) for r in cells) for i in range(len(HEADER))]
    lines = []
    for n, row in enumerate(cells):
        lines.append(
            "| "
            + " | ".join(
                c.ljust(w) if i < 2 else c.rjust(w)
                for i, (c, w) in enumerate(zip(row, widths, strict=True))
            )
            + " |"
        )
        if n == 0:
            lines.append("|" + "|".join("-" * (w + 2) for w in widths) + "|")
    return "\n".join(lines)


def write_plots(rows: list[Row], out_dir: str | Path) -> list[Path]:
    """One PNG per scenario: the paths side by side with the route, and the cross-track errors."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for name in dict.fromkeys(r.scenario for r in rows):
        group = [r for r in rows if r.scenario == name]
        fig, (ax_path, ax_xte) = plt.subplots(1, 2, figsize=(14, 6))
        wps = group[0].result.scenario.waypoints
        ax_path.plot([p[0] for p in wps], [p[1] for p in wps], "k--", lw=1, label="route")
        for r in group:
            tr = r.result.trajectory
            ax_path.plot(tr.x, tr.y, lw=1, label=r.label)
            xte = [
                e * 1000 if s else float("nan")
                for e, s in zip(r.scoring.xte, r.scoring.scored, strict=True)
            ]
            ax_xte.plot(tr.t, xte, lw=0.8, label=r.label)
        ax_path.set_aspect("equal", adjustable="datalim")
        ax_path.set_xlabel("east (m)")
        ax_path.set_ylabel("north (m)")
        ax_path.set_title(f"{name}: true paths")
        ax_path.legend(fontsize=8)
        ax_xte.axhline(55, color="grey", lw=0.5)
        ax_xte.axhline(-55, color="grey", lw=0.5)
        ax_xte.set_ylim(-300, 300)
        ax_xte.set_xlabel("time (s)")
        ax_xte.set_ylabel("scored cross-track error (mm)")
        ax_xte.set_title("cross-track error after acquisition (±55 mm: r.1)")
        ax_xte.legend(fontsize=8)
        fig.tight_layout()
        path = out / f"{name}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)
    return written
