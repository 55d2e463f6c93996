"""The figures: xte.png zoomed on the r.1 band with the join marked, merged waypoint labels, and
the per-law panels of `altar bench controllers`."""

from __future__ import annotations

import math
import tomllib

import pytest

from altar.sim.compare import Row, controllers_figure
from altar.sim.metrics import score_scenario
from altar.sim.plots import XTE_VIEW_MIN_M, path_figure, waypoint_labels, write_plots, xte_figure
from altar.sim.plots import xte_view as view_of
from altar.sim.run import SimResult, simulate
from altar.sim.scenario import parse_scenario
from altar.sim.trajectory import Trajectory


def test_xte_view_keeps_the_band_and_every_scored_sample_and_clips_the_join():
    # A join from 3 m (unscored), then 30 mm scored.
    xte = [3.0, 2.0, 0.5, 0.05, 0.03, -0.02, 0.0]
    scored = [False, False, False, True, True, True, True]
    v = view_of(xte, scored)
    assert v.limit_m == XTE_VIEW_MIN_M  # 80 mm: the ±55 mm band in view, not ±3 m
    assert len(v.off_scale) == 1
    run = v.off_scale[0]
    assert (run.first, run.last, run.peak_m) == (0, 2, 3.0)
    # A law 0.5 m off after acquisition: the scale grows to show it (10 % headroom).
    v2 = view_of([0.0, -0.5, 0.1], [True, True, True])
    assert v2.limit_m == pytest.approx(0.55) and v2.off_scale == ()


def test_coincident_waypoints_share_one_label():
    seed_route = [(0, 0), (20, 0), (20, 20), (5, 5), (0, 20), (0, 0)]
    labels = waypoint_labels(seed_route, 0.6)
    assert [text for _, text in labels] == ["0, 5", "1", "2", "3", "4"]
    assert labels[0][0] == (0.0, 0.0)


def _run(text, controller="helmsman"):
    sc = parse_scenario(tomllib.loads(text))
    r = simulate(sc, controller)
    return r, score_scenario(r.trajectory, sc)


def _join(lateral_m, wobble_m):
    """A hand-made run onto [(0, 0), (12, 0)] from `lateral_m` off: straight at the line at 45°,
    then along it with a sinusoidal error of amplitude `wobble_m`, then the final standstill."""
    sc = parse_scenario({"waypoints": [[0, 0], [12, 0]], "name": "join"})
    tr = Trajectory()
    n_in = int(lateral_m / 0.05)
    for k in range(n_in):
        x = 0.05 * k
        tr.append(0.01 * k, x, lateral_m - x, -math.pi / 4, 1.0, 0.0, 1.0, 1.0, 0, 1)
    for k in range(0, 400):
        x = lateral_m + 0.02 * k
        y = wobble_m * math.sin(k / 20)
        tr.append(0.01 * (n_in + k), x, y, 0.0, 1.0, 0.0, 1.0, 1.0, 0, 1)
    for _ in range(60):
        tr.append(tr.t[-1] + 0.01, tr.x[-1], tr.y[-1], 0.0, 0.0, 0.0, 0.0, 0.0, -1, 1)
    r = SimResult(sc, "hand-made", tr)
    return r, score_scenario(tr, sc)


@pytest.fixture(scope="module")
def join3():
    # 3 m off the line: the join is off scale on a ±80 mm axis.
    return _join(3.0, 0.02)


def test_xte_png_is_zoomed_on_the_band_with_the_join_marked(join3, tmp_path):
    r, scoring = join3
    fig = xte_figure(r, scoring)
    ax = fig.axes[0]
    lo, hi = ax.get_ylim()
    scored = [abs(e) for e, s in zip(scoring.xte, scoring.scored, strict=True) if s]
    assert hi == -lo and hi <= max(80.0, 1100 * max(scored)) + 1e-9
    assert hi < 200.0  # millimetres: the 3 m join does not set the scale
    marks = [t.get_text() for t in ax.texts]
    assert any(m.startswith("+3.00 m") for m in marks)  # the join, marked with its peak
    paths = write_plots(r, scoring, tmp_path)
    assert [p.name for p in paths] == ["path.png", "xte.png", "finish.png"]
    assert all(p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in paths)


def test_path_figure_merges_the_labels_where_the_route_closes(tmp_path):
    r, _ = _run("waypoints = [[0, 0], [6, 0], [6, 6], [0, 0]]\nduration_limit_s = 2\n", "helmsman")
    texts = [t.get_text() for t in path_figure(r).axes[0].texts]
    assert texts == ["0, 3", "1", "2"]


def test_bench_plot_has_one_row_of_panels_per_law_each_on_its_own_scale(join3):
    good_r, good_s = join3
    bad_r, bad_s = _join(3.0, 0.4)  # a law 0.4 m off after acquisition
    rows = [
        Row("join", "good", good_s.metrics, 1.0, good_r, good_s),
        Row("join", "bad", bad_s.metrics, 1.0, bad_r, bad_s),
    ]
    fig = controllers_figure(rows)
    assert len(fig.axes) == 4  # path + cross-track, per law
    xte_axes = fig.axes[1::2]
    for ax, row in zip(xte_axes, rows, strict=True):
        assert ax.get_title().startswith(row.label)
        worst = max(
            (abs(e) for e, s in zip(row.scoring.xte, row.scoring.scored, strict=True) if s),
            default=0.0,
        )
        assert ax.get_ylim()[1] == pytest.approx(max(80.0, 1100 * worst))
    # Each law on its own scale: ±80 mm for the good one, ±0.44 m for the bad one.
    assert xte_axes[0].get_ylim()[1] == pytest.approx(80.0)
    assert xte_axes[1].get_ylim()[1] == pytest.approx(440.0, rel=1e-3)
