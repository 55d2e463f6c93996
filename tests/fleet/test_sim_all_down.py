"""`altar fleet sim` with every robot down: the field is not finished (exit 3), and the run ends
once they stand instead of running on to the duration limit."""

from __future__ import annotations

import contextlib
import io
import json
from pathlib import Path

from altar.cli import main

FIELD = Path(__file__).parents[1] / "fleetnet" / "data" / "field_36x30.geojson"


def test_every_robot_down_is_not_a_finished_field(tmp_path: Path) -> None:
    scenario = tmp_path / "down.toml"
    scenario.write_text(
        f"""
name = "all-down"
duration_limit_s = 600
[field]
file = "{FIELD}"
width_m = 6.0
angle_deg = 90
[[robots]]
name = "a"
[[robots]]
name = "b"
[[faults.robot]]
robot = "a"
kind = "stop"
at_s = 10.0
[[faults.robot]]
robot = "b"
kind = "stop"
at_s = 12.0
""",
        encoding="utf-8",
    )
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(
            ["fleet", "sim", "--scenario", str(scenario), "--json", "--log-dir", str(tmp_path)]
        )
    assert rc == 3, err.getvalue()
    fl = json.loads(out.getvalue())["fleet"]
    assert fl["finished"] is False and fl["time_s"] is None
    assert [p["stopped"] for p in fl["per_robot"]] == ["safety_stop", "safety_stop"]
    # It ended when both stood, not at the 600 s limit.
    last_t = float((tmp_path / "a.csv").read_text().splitlines()[-1].split(",")[0])
    assert last_t < 30.0
