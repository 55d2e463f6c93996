"""Figures like the worksheets' 5.11/8.1 (path), 5.12/8.2 (cross-track error), 8.4 (finish)."""

from __future__ import annotations

import math
from pathlib import Path

from altar.sim.metrics import Scoring, merged_waypoints
from altar.sim.run import SimResult

#: Seconds of the finish shown in the distance-to-end plot (figure 8.4 shows the last two).
FINISH_WINDOW_S = 3.0


def write_plots(result: SimResult, scoring: Scoring, out_dir: str | Path) -> list[Path]:
    """Write path.png, xte.png and finish.png into out_dir; return their paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    tr = result.trajectory
    wps = merged_waypoints(result.scenario.waypoints)
    title = f"{result.scenario.name} — {result.controller}"
    paths = []

    fig, ax = plt.subplots(figsize=(7, 7))
    ax.plot([p[0] for p in wps], [p[1] for p in wps], "k--", lw=1, label="route")
    ax.plot([p[0] for p in wps], [p[1] for p in wps], "ks", ms=5)
    for i, p in enumerate(wps):
        ax.annotate(str(i + 1), p, textcoords="offset points", xytext=(5, 5))
    ax.plot(tr.x, tr.y, "b-", lw=1.2, label="vehicle (true centre)")
    aims = [(a.aim_x_m, a.aim_y_m) for a in result.aims[::5]]
    points = [(x, y) for x, y in aims if x is not None and y is not None]
    ax.plot([p[0] for p in points], [p[1] for p in points], "r.", ms=3, label="aiming point")
    ax.set_xlabel("east [m]")
    ax.set_ylabel("north [m]")
    ax.set_aspect("equal")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best")
    ax.set_title(title)
    paths.append(_save(fig, out / "path.png"))

    fig, ax = plt.subplots(figsize=(9, 4))
    ax.plot(tr.t, scoring.xte, "b-", lw=1, label="cross-track error (all samples)")
    scored = [e if s else math.nan for e, s in zip(scoring.xte, scoring.scored, strict=True)]
    ax.plot(tr.t, scored, "g-", lw=1.5, label="scored (after acquisition)")
    for lim in (0.055, -0.055):
        ax.axhline(lim, color="r", ls=":", lw=1)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("orthogonal error [m] (left +)")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best")
    ax.set_title(title + " — r.1 limits ±55 mm dotted")
    paths.append(_save(fig, out / "xte.png"))

    fig, ax = plt.subplots(figsize=(7, 4))
    end = wps[-1]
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
    ax.set_title(title + " — finish")
    paths.append(_save(fig, out / "finish.png"))
    return paths


def _save(fig: object, path: Path) -> Path:
    import matplotlib.pyplot as plt

    fig.savefig(path, dpi=100, bbox_inches="tight")  # type: ignore[attr-defined]
    plt.close(fig)  # type: ignore[arg-type]
    return path
