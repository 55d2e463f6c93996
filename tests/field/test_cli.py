"""`altar field plan` and the [field] scenario table: outputs, and one-line errors with exit 2."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from altar.cli import main
from altar.cli.mcc_cmd import read_route
from altar.sim.scenario import ScenarioError, load_scenario

DATA = Path(__file__).parent / "data"
STRIP = DATA / "strip.geojson"


def test_plan_json_csv_geojson_plot(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    csv = tmp_path / "route.csv"
    args = ["field", "plan", str(STRIP), "--width", "1.5", "--angle", "90"]
    assert main([*args, "--json", "--out", str(csv), "--plot", str(tmp_path)]) == 0
    out = json.loads(capsys.readouterr().out)
    for key in ("rows", "waypoints", "distance_m", "work_time_s", "turn_time_s", "angle_deg"):
        assert key in out
    assert out["field_m2"] == pytest.approx(1920.0, rel=1e-4)
    assert out["speed_mps"] > 0 and out["rows"] == 12
    route = read_route(csv)  # what `altar mcc route send` reads
    assert len(route) == out["waypoints"]
    assert csv.read_text().startswith("lat,lon\n")
    gj = tmp_path / "route.geojson"
    assert main([*args, "--out", str(gj)]) == 0
    kinds = {f["properties"].get("kind") for f in json.loads(gj.read_text())["features"]}
    assert {"row", "turn", "headland"} <= kinds
    assert (tmp_path / "plan.png").stat().st_size > 10_000


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["--width", "1.5", "--pattern", "boustrophedon"], "--pattern snake"),
        (["--width", "1.5", "--pattern", "zigzag"], "zigzag"),
        (["--width", "1.5", "--angle", "north"], "--angle"),
        (["--width", "40"], "too small"),
        (["--width", "1.5", "--max-distance", "30"], "max_waypoint_distance_m"),
        (["--width", "1.5", "--out", "route.txt"], ".csv or .geojson"),
    ],
)
def test_plan_errors_are_one_line(
    argv: list[str], needle: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["field", "plan", str(STRIP), *argv]) == 2
    err = capsys.readouterr().err
    assert needle in err and err.count("\n") <= 2 and "Traceback" not in err


def test_bad_file_and_parts(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.wkt"
    bad.write_text("POLYGON ((0 50, 1 50, 1 51, 0 50.5))")
    assert main(["field", "plan", str(bad), "--width", "1"]) == 2
    assert "not closed" in capsys.readouterr().err
    iowa = DATA / "us_iowa_two_cells.geojson"
    assert main(["field", "plan", str(iowa), "--width", "3"]) == 2
    assert "--part" in capsys.readouterr().err


def test_scenario_field_table(tmp_path: Path) -> None:
    sc = load_scenario(DATA / "strip-field.toml")
    assert sc.field_run is not None
    assert sc.origin == pytest.approx(sc.field_run.local.origin)
    assert sc.waypoints == sc.field_run.plan.waypoints
    bad = tmp_path / "bad.toml"
    bad.write_text(f'[field]\nfile = "{STRIP}"\nwidth_m = 1.5\nspacing = 2\n')
    with pytest.raises(ScenarioError, match=r"field\.spacing"):
        load_scenario(bad)
    bad.write_text(f'waypoints = [[0, 0], [1, 0]]\n[field]\nfile = "{STRIP}"\nwidth_m = 1.5\n')
    with pytest.raises(ScenarioError, match="give neither"):
        load_scenario(bad)
    bad.write_text('[field]\nfile = "missing.geojson"\nwidth_m = 1.5\n')
    with pytest.raises(ScenarioError, match="cannot read"):
        load_scenario(bad)
