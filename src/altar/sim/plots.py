"""Figures like the worksheets' 5.11/8.1 (path), 5.12/8.2 (cross-track error), 8.4 (finish).

The cross-track figure is scaled to the scored samples (never tighter than r.1's band plus a
margin), so a 55 mm band stays readable next to a join from metres away; the unscored samples that
leave the scale are clipped and marked with their peak.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from altar.sim.metrics import ACQUIRE_XTE_M, MERGE_DISTANCE_M, Scoring, merged_waypoints
from altar.sim.run import SimResult

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

Point = tuple[float, float]

#: Seconds of the finish shown in the distance-to-end plot (figure 8.4 shows the last two).
FINISH_WINDOW_S = 3.0
#: The cross-track axis never shows less than ±this, so the r.1 band (±55 mm) sits inside (m).
XTE_VIEW_MIN_M = 0.08
#: Headroom above the largest scored error (fraction).
XTE_VIEW_MARGIN = 0.1
#: Waypoints closer than this fraction of the route's extent share one label ("0, 5").
LABEL_MERGE_FRACTION = 0.03


@dataclass(frozen=True, slots=True)
class OffScale:
    """A run of samples beyond the cross-track axis (never scored ones: a join or a turn)."""

    first: int
    last: int
    peak_m: float  # the signed error of largest magnitude in the run


@dataclass(frozen=True, slots=True)
class XteView:
    limit_m: float  # the axis shows ±limit_m
    off_scale: tuple[OffScale, ...]


def xte_view(xte: Sequence[float], scored: Sequence[bool]) -> XteView:
    """The cross-track axis: every scored sample in view, at least ±XTE_VIEW_MIN_M."""
    worst = max((abs(e) for e, s in zip(xte, scored, strict=True) if s), default=0.0)
    limit = max(XTE_VIEW_MIN_M, worst * (1.0 + XTE_VIEW_MARGIN))
    runs: list[OffScale] = []
    start: int | None = None
    peak = 0.0
    for i, e in enumerate([*xte, 0.0]):  # a trailing 0 closes a run at the end
        if abs(e) > limit:
            if start is None:
                start, peak = i, e
            elif abs(e) > abs(peak):
                peak = e
        elif start is not None:
            runs.append(OffScale(start, i - 1, peak))
            start = None
    return XteView(limit, tuple(runs))


def waypoint_labels(waypoints: Sequence[Point], close_m: float) -> list[tuple[Point, str]]:
    """One label per place: the 0-based indices of the waypoints within close_m of it ("0, 5"
    where a route closes on itself), so labels of coincident waypoints don't overlap."""
    groups: list[tuple[Point, list[int]]] = []
    for i, (x, y) in enumerate(waypoints):
        for (gx, gy), members in groups:
            if math.hypot(x - gx, y - gy) <= close_m:
                members.append(i)
                break
        else:
            groups.append(((float(x), float(y)), [i]))
    return [(p, ", ".join(str(i) for i in members)) for p, members in groups]


def _label_distance(waypoints: Sequence[Point]) -> float:
    xs = [p[0] for p in waypoints]
    ys = [p[1] for p in waypoints]
    extent = max(max(xs) - min(xs), max(ys) - min(ys), 0.0)
    return max(MERGE_DISTANCE_M, LABEL_MERGE_FRACTION * extent)


def draw_waypoints(ax: Axes, waypoints: Sequence[Point]) -> None:
    """The route dashed, its waypoints as squares, labelled by index (coincident ones merged)."""
    ax.plot([p[0] for p in waypoints], [p[1] for p in waypoints], "k--", lw=1, label="route")
    ax.plot([p[0] for p in waypoints], [p[1] for p in waypoints], "ks", ms=5)
    for p, text in waypoint_labels(waypoints, _label_distance(waypoints)):
        ax.annotate(text, p, textcoords="offset points", xytext=(5, 5))


def draw_xte(
    ax: Axes, t: Sequence[float], xte: Sequence[float], scored: Sequence[bool], label: str = ""
) -> XteView:
    """Cross-track error in mm: unscored grey, scored green, the r.1 band dotted, the axis per
    `xte_view`, and each off-scale run shaded and marked with its peak."""
    view = xte_view(xte, scored)
    lim_mm = view.limit_m * 1000
    ax.plot(
        t,
        [max(-lim_mm, min(lim_mm, e * 1000)) for e in xte],
        color="0.6",
        lw=0.8,
        label="not scored (join, turn zone)",
    )
    kept = [e * 1000 if s else math.nan for e, s in zip(xte, scored, strict=True)]
    ax.plot(t, kept, "g-", lw=1.2, label=f"scored{' ' + label if label else ''}")
    band = ACQUIRE_XTE_M * 1000
    for lim in (band, -band):
        ax.axhline(lim, color="r", ls=":", lw=1)
    for n, run in enumerate(view.off_scale):
        ax.axvspan(t[run.first], t[run.last], color="0.85", lw=0)
        edge = math.copysign(lim_mm, run.peak_m)
        ax.plot(
            [t[run.first]],
            [edge * 0.97],
            marker="^" if edge > 0 else "v",
            color="0.3",
            ls="none",
            label="" if n else "not scored, off scale (peak in m)",
        )
        ax.annotate(
            f"{run.peak_m:+.2f} m",
            (t[run.first], edge),
            xytext=(5, -11 if edge > 0 else 3),
            textcoords="offset points",
            fontsize=8,
            color="0.3",
        )
    ax.set_ylim(-lim_mm, lim_mm)
    ax.grid(True, alpha=0.3)
    return view


def path_figure(result: SimResult) -> Figure:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7, 7))
    ax = fig.add_subplot()
    tr = result.trajectory
    draw_waypoints(ax, list(result.scenario.waypoints))
    ax.plot(tr.x, tr.y, "b-", lw=1.2, label="vehicle (true centre)")
    aims = [(a.aim_x_m, a.aim_y_m) for a in result.aims[::5]]
    points = [(x, y) for x, y in aims if x is not None and y is not None]
    ax.plot([p[0] for p in points], [p[1] for p in points], "r.", ms=3, label="aiming point")
    ax.set_xlabel("east [m]")
    ax.set_ylabel("north [m]")
    ax.set_aspect("equal")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best")
    ax.set_title(_title(result))
    return fig


def xte_figure(result: SimResult, scoring: Scoring) -> Figure:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(9, 4))
    ax = fig.add_subplot()
    draw_xte(ax, result.trajectory.t, scoring.xte, scoring.scored)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("orthogonal error [mm] (left +)")
    ax.legend(loc="best", fontsize=8)
    ax.set_title(_title(result) + " — r.1 limits ±55 mm dotted")
    return fig


def finish_figure(result: SimResult) -> Figure:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7, 4))
    ax = fig.add_subplot()
    tr = result.trajectory
    end = merged_waypoints(result.scenario.waypoints)[-1]
    t_end = tr.t[-1]
    idx = [i for i, t in enumerate(tr.t) if t >= t_end - FINISH_WINDOW_S]
    ax.plot(
        [tr.t[i] for i in idx],
        [math.hypot(tr.x[i] - end[0], tr.y[i] - end[1]) * 1000 for i in idx],
        "b-",
    )
    ax.axhline(55, color="r", ls=":", lw=1, label="r.2 limit 55 mm")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("distance to end point [mm]")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best")
    ax.set_title(_title(result) + " — finish")
    return fig


def write_plots(result: SimResult, scoring: Scoring, out_dir: str | Path) -> list[Path]:
    """Write path.png, xte.png and finish.png into out_dir; return their paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    return [
        save(path_figure(result), out / "path.png"),
        save(xte_figure(result, scoring), out / "xte.png"),
        save(finish_figure(result), out / "finish.png"),
    ]


def _title(result: SimResult) -> str:
    return f"{result.scenario.name} — {result.controller}"


def save(fig: Figure, path: Path, dpi: int = 100) -> Path:
    # A bare Figure (no pyplot): nothing global to close, no GUI backend involved.
    fig.savefig(path, dpi=dpi, bbox_inches="tight")
    return path
