"""Pictures of field work: the plan (boundary, headlands, rows, route) and the coverage map."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from shapely.geometry.base import BaseGeometry

from altar.field.coverage import Coverage
from altar.field.plan import FieldPlan

_COLOURS = {"row": "tab:green", "turn": "tab:orange", "headland": "tab:blue", "transit": "0.5"}


def _fill(ax: Any, geom: BaseGeometry, colour: str, label: str, alpha: float = 1.0) -> None:
    from matplotlib.patches import PathPatch
    from matplotlib.path import Path as MplPath

    first = True
    for g in getattr(geom, "geoms", [geom]):
        if g.is_empty or g.geom_type != "Polygon":
            continue
        verts: list[tuple[float, float]] = []
        codes: list[int] = []
        for ring in [g.exterior, *g.interiors]:
            pts = list(ring.coords)
            verts += pts
            codes += [int(MplPath.MOVETO)] + [int(MplPath.LINETO)] * (len(pts) - 2)
            codes.append(int(MplPath.CLOSEPOLY))
        patch = PathPatch(
            MplPath(verts, codes),
            facecolor=colour,
            alpha=alpha,
            lw=0,
            label=label if first else None,
        )
        ax.add_patch(patch)
        first = False


def _boundary(ax: Any, plan: FieldPlan) -> None:
    f = plan.field
    ax.plot(*f.exterior.xy, color="black", lw=1.2, label="boundary")
    for r in f.interiors:
        ax.plot(*r.xy, color="black", lw=1.2)
    ax.plot(*plan.inner.exterior.xy, color="0.6", lw=0.6, ls="--", label="headland edge")


def write_plan_plot(plan: FieldPlan, directory: str | Path, name: str = "plan.png") -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(9, 9))
    _boundary(ax, plan)
    w = plan.waypoints
    seen: set[str] = set()
    for i, kind in enumerate(plan.kinds):
        ax.plot(
            [w[i][0], w[i + 1][0]],
            [w[i][1], w[i + 1][1]],
            color=_COLOURS.get(kind, "k"),
            lw=0.8,
            label=kind if kind not in seen else None,
        )
        seen.add(kind)
    ax.plot(*w[0], "go", label="start")
    ax.plot(*w[-1], "rs", label="end")
    ax.set_aspect("equal")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_title(
        f"{len(plan.rows)} rows at {plan.angle_deg:.1f}°, {plan.pattern}, "
        f"{plan.headland_passes} headland passes, width {plan.width_m:g} m"
    )
    ax.legend(loc="upper right", fontsize=8)
    path = out / name
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def write_coverage_plot(
    plan: FieldPlan,
    cov: Coverage,
    directory: str | Path,
    path_xy: tuple[list[float], list[float]] | None = None,
    name: str = "coverage.png",
) -> Path:
    """Covered (green), skipped (red), overlapped (orange), trodden (brown), body outside
    (magenta)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(10, 10))
    _fill(ax, cov.covered, "#b7e4b0", "covered")
    _fill(ax, cov.overlap, "#f4a742", "overlap (≥ 2 passes)")
    _fill(ax, cov.skipped, "#e03131", "skipped")
    _fill(ax, cov.trodden, "#7b4a1e", "crop trodden")
    _fill(ax, cov.outside, "#d000d0", "body outside")
    _boundary(ax, plan)
    if path_xy is not None:
        ax.plot(path_xy[0], path_xy[1], color="k", lw=0.3, label="path")
    f = cov.figures
    ax.set_title(
        f"coverage {100 * f['coverage_ratio']:.2f} %, skipped {f['skipped_m2']:.2f} m², "
        f"overlap {f['overlap_pp']:+.2f} pp, outside {f['outside_m2']:.3f} m², "
        f"trodden {f['crop_trodden_m2']:.2f} m²",
        fontsize=9,
    )
    ax.set_aspect("equal")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.legend(loc="upper right", fontsize=8)
    path = out / name
    fig.savefig(path, dpi=150)
    plt.close(fig)
    return path
