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
from typing import TYPE_CHECKING, Any

from altar.sim.metrics import Scoring, score_scenario
from altar.sim.run import SimResult, simulate
from altar.sim.scenario import Scenario, SensorSettings, VehicleSettings

if TYPE_CHECKING:
    from matplotlib.figure import Figure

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
    "settled max mm",
    "join m",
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
    safety = result.stop_reason is not None
    return result, score_scenario(result.trajectory, scenario, safety_stop=safety)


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
                _mm(m["settled_max_xte_m"]),
                "-" if m["acquire_m"] is None else f"{m['acquire_m']:.2f}",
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


def controllers_figure(group: list[Row]) -> Figure:
    """One scenario: a row of panels per law — its true path on the route, and its cross-track
    error in mm scaled to its own scored samples (plots.xte_view), so a 20 mm law stays readable
    beside a 1 m one."""
    from matplotlib.figure import Figure

    from altar.sim.plots import draw_waypoints, draw_xte

    fig = Figure(figsize=(13, 2.6 * len(group) + 0.6))
    axes = fig.subplots(len(group), 2, squeeze=False, width_ratios=(1, 2.2))
    wps = list(group[0].result.scenario.waypoints)
    for (ax_path, ax_xte), r in zip(axes, group, strict=True):
        tr = r.result.trajectory
        draw_waypoints(ax_path, wps)
        ax_path.plot(tr.x, tr.y, "b-", lw=1)
        ax_path.set_aspect("equal", adjustable="datalim")
        ax_path.set_ylabel(r.label, fontsize=11, fontweight="bold")
        draw_xte(ax_xte, tr.t, r.scoring.xte, r.scoring.scored)
        m = r.metrics
        ax_xte.set_title(
            f"{r.label}: max {_mm(m['max_xte_m'])} mm, settled max {_mm(m['settled_max_xte_m'])}"
            f" mm, stop {_mm(m['stop_error_m'])} mm",
            fontsize=9,
        )
        ax_xte.set_ylabel("xte (mm)")
    axes[0][0].set_title(f"{group[0].scenario}: true paths", fontsize=10)
    axes[0][1].legend(fontsize=7, loc="upper right")
    axes[-1][0].set_xlabel("east (m)")
    axes[-1][1].set_xlabel("time (s)")
    fig.suptitle(
        f"{group[0].scenario}: cross-track error per law (±55 mm dotted: r.1; grey: not scored)"
    )
    fig.tight_layout()
    return fig


def write_plots(rows: list[Row], out_dir: str | Path) -> list[Path]:
    """One PNG per scenario (`controllers_figure`)."""
    from altar.sim.plots import save

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for name in dict.fromkeys(r.scenario for r in rows):
        group = [r for r in rows if r.scenario == name]
        written.append(save(controllers_figure(group), out / f"{name}.png", dpi=90))
    return written
