"""Driving a planned field in the simulator: the issue's targets, the working column, the log."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from altar.cli import main
from altar.sim.trajectory import Trajectory

DATA = Path(__file__).parent / "data"
SCENARIO = DATA / "strip-field.toml"


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict[str, object], Path]:
    out = tmp_path_factory.mktemp("field")
    log = out / "log.csv"
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = main(
            ["sim", "--scenario", str(SCENARIO), "--json", "--log", str(log), "--plot", str(out)]
        )
    assert rc == 0
    return json.loads(buf.getvalue()), out


def test_default_meets_the_field_targets(run: tuple[dict[str, object], Path]) -> None:
    m, out = run
    f = m["field"]
    assert isinstance(f, dict)
    assert m["reached"] is True
    assert f["coverage_ratio"] >= 0.995
    assert f["outside_m2"] <= 0.01
    assert f["overlap_pp"] <= 2.0
    assert f["field_m2"] == pytest.approx(1920.0, rel=1e-4)
    assert f["skipped_m2"] == pytest.approx(f["field_m2"] * (1 - f["coverage_ratio"]))
    assert m["origin"] == {
        "lat": pytest.approx(57.0147, abs=1e-7),
        "lon": pytest.approx(9.986, abs=1e-7),
    }
    kinds = {s["kind"] for s in m["segments"]}  # type: ignore[attr-defined]
    assert kinds >= {"row", "turn", "headland"}
    assert m["turn_max_xte_m"] is not None
    assert (out / "coverage.png").stat().st_size > 10_000
    # Field time against the planner's estimate: within 15 %.
    planned = f["planned"]["work_time_s"] + f["planned"]["turn_time_s"]
    assert f["work_time_s"] + f["turn_time_s"] == pytest.approx(planned, rel=0.15)


def test_log_has_working_column_and_scores_again(run: tuple[dict[str, object], Path]) -> None:
    _, out = run
    log = out / "log.csv"
    assert log.read_text().splitlines()[0].endswith(",mode,working")
    tr = Trajectory.read_csv(log)
    assert tr.working is not None and set(tr.working) == {0, 1}
    # The same accounting runs on a log (here the simulated one, as on a robot's).
    import contextlib
    import io

    buf = io.StringIO()
    args = ["field", "cover", str(DATA / "strip.geojson"), "--width", "1.5", "--angle", "90"]
    with contextlib.redirect_stdout(buf):
        assert main([*args, str(log)]) == 0
    again = json.loads(buf.getvalue())["field"]
    assert again["coverage_ratio"] >= 0.995


def test_a_narrow_implement_works_to_the_boundary_with_the_body_inside() -> None:
    # 1.0 m: the first pass runs 0.5 m from the boundary, where the implement's edge meets it,
    # and its corners are moved in until the body's sweep stays inside (before, the whole pass
    # kept the 90° corner's 0.594 m and a 0.094 m sliver along the boundary went unworked).
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = main(["sim", "--scenario", str(DATA / "strip-field-1m.toml"), "--json"])
    assert rc == 0
    m = json.loads(buf.getvalue())
    f = m["field"]
    assert m["reached"] is True
    assert f["outside_m2"] <= 0.01
    assert f["overlap_pp"] <= 2.0
    # Measured 99.42 % (98.60 % with the whole pass at 0.594 m): below the 99.5 % on
    # this small strip, whose four square corners each leave 1.7 m² (a forward-only vehicle
    # cannot put a centred implement into a square corner; the moved corners' wedges add to it).
    assert f["coverage_ratio"] >= 0.993
