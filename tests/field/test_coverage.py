"""Coverage accounting on hand-made trajectories, independent of any guidance law."""

from __future__ import annotations

import numpy as np
import pytest
from shapely.geometry import box

from altar.field.coverage import coverage, raster_area
from altar.field.plan import FieldPlan
from altar.vehicle.params import ROBUROC4

FIELD = box(0, 0, 20, 4)


def _plan(width: float = 2.0) -> FieldPlan:
    return FieldPlan(
        waypoints=((0.0, 2.0), (20.0, 2.0)),
        kinds=("row",),
        rows=(((0.0, 2.0), (20.0, 2.0)),),
        headlands=(),
        field=FIELD,
        inner=FIELD,
        width_m=width,
        headland_passes=0,
        angle_deg=90.0,
        pattern="boustrophedon",
        tight_turns=0,
    )


def _drive(y: float, step: float = 0.02) -> dict[str, np.ndarray]:
    x = np.arange(0.0, 20.0 + step / 2, step)
    return {
        "t": x / 2.0,
        "x": x,
        "y": np.full_like(x, y),
        "h": np.zeros_like(x),
        "v": np.full_like(x, 2.0),
    }


def test_exact_drive_covers_its_strip_and_treads_nothing() -> None:
    d = _drive(2.0)
    seg = [0] * len(d["x"])
    cov = coverage(_plan(), d["t"], d["x"], d["y"], d["h"], seg, ROBUROC4, d["v"])
    f = cov.figures
    assert f["coverage_ratio"] == pytest.approx(0.5, abs=1e-3)  # a 2 m strip of a 4 m field
    assert f["skipped_m2"] == pytest.approx(40.0, abs=0.1)
    assert f["overlap_pp"] == pytest.approx(0.0, abs=1e-6)
    assert f["crop_trodden_m2"] == pytest.approx(0.0, abs=0.01)
    # The body sticks out past both ends by half its length: 2 x 0.69 m x 0.812 m.
    expected_out = 2 * ROBUROC4.length_m / 2 * ROBUROC4.width_m
    assert f["outside_m2"] == pytest.approx(expected_out, rel=0.02)
    assert f["work_time_s"] == pytest.approx(10.0, abs=0.02) and f["turn_time_s"] == 0.0


def test_offset_drive_treads_outside_the_planned_wheel_tracks() -> None:
    d = _drive(2.08)  # 8 cm beside the line: each tyre leaves 8 cm of its track over 20 m
    seg = [0] * len(d["x"])
    f = coverage(_plan(), d["t"], d["x"], d["y"], d["h"], seg, ROBUROC4, d["v"]).figures
    # 2 tyres x 0.08 m x 20 m, counted in 2 cm cells: within one cell across each band.
    assert f["crop_trodden_m2"] == pytest.approx(2 * 0.08 * 20.0, abs=2 * 0.02 * 20.0)


def test_two_passes_over_the_same_strip_overlap() -> None:
    d = _drive(2.0)
    n = len(d["x"])
    # Out along the row, a non-working gap, and back along it: the plan has one pass only.
    x = np.concatenate([d["x"], d["x"][::-1]])
    y = np.concatenate([d["y"], d["y"]])
    t = np.arange(2 * n) * 0.01
    h = np.concatenate([np.zeros(n), np.full(n, np.pi)])
    seg = [0] * n + [1] * 5 + [0] * (n - 5)  # segment 1 does not exist: not working
    f = coverage(_plan(), t, x, y, h, seg, ROBUROC4).figures
    # Everything covered twice except the 5 samples (10 cm) of the gap.
    assert f["overlap_pp"] == pytest.approx(100.0 * 2.0 * 19.9 / 80.0, rel=0.01)


def test_raster_counts_cells_of_two_centimetres() -> None:
    assert raster_area(box(0, 0, 1, 1)) == pytest.approx(1.0)
    assert raster_area(box(0.011, 0.0, 0.029, 1.0)) == 0.0  # between the centres 0.01 and 0.03
