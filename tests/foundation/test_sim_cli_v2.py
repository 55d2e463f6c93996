"""`altar sim` and friends, version 2: the new metrics end to end and the papercuts of issue 12."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from altar.cli import main

V2_KEYS = {"acquire_m", "settled_max_xte_m", "settled_rms_xte_m", "safety_stop", "duration_limited"}


def _scenario(tmp_path: Path, text: str, name: str = "s.toml") -> str:
    p = tmp_path / name
    p.write_text(text)
    return str(p)


def test_json_has_the_version_2_metrics_and_the_origin(tmp_path, capsys):
    sc = _scenario(
        tmp_path,
        "origin = { lat = 55.5, lon = 12.25 }\nwaypoints = [[0, 0], [8, 0]]\n"
        'controller = "helmsman"\nstart = { x = 0.0, y = 1.0, heading_deg = 0.0 }\n',
    )
    assert main(["sim", "--scenario", sc, "--json"]) == 0
    m = json.loads(capsys.readouterr().out)
    assert V2_KEYS | {"origin"} <= set(m)
    assert m["origin"] == {"lat": 55.5, "lon": 12.25}
    assert {"acquire_m", "settled_max_xte_m", "settled_rms_xte_m"} <= set(m["segments"][0])
    assert m["reached"] and m["safety_stop"] is False and m["duration_limited"] is False
    assert 0.0 < m["acquire_m"] < 8.0 and m["settled_max_xte_m"] is not None


def test_the_duration_limit_cutting_a_run_short_is_said(tmp_path, capsys):
    sc = _scenario(
        tmp_path, 'waypoints = [[0, 0], [100, 0]]\nduration_limit_s = 5\ncontroller = "helmsman"\n'
    )
    assert main(["sim", "--scenario", sc]) == 0
    out = capsys.readouterr().out
    assert "the duration limit (5 s, duration_limit_s) ended the run" in out
    assert main(["sim", "--scenario", sc, "--json"]) == 0
    cap = capsys.readouterr()
    m = json.loads(cap.out)
    assert m["duration_limited"] is True and m["reached"] is False
    assert "duration limit (5 s" in cap.err
    # A run that finishes says nothing of the kind.
    ok = _scenario(tmp_path, 'waypoints = [[0, 0], [5, 0]]\ncontroller = "helmsman"\n', "ok.toml")
    assert main(["sim", "--scenario", ok]) == 0
    assert "duration limit" not in capsys.readouterr().out


def test_safety_stop_in_sim_and_in_the_log(tmp_path, capsys):
    # A GPS outage longer than the bridge: the chain stops the run (0x03).
    sc = _scenario(
        tmp_path,
        'waypoints = [[0, 0], [60, 0]]\ncontroller = "helmsman"\n'
        "[sensors]\ngps_outages = [[5.0, 9.0]]\n",
    )
    log = tmp_path / "run.csv"
    assert main(["sim", "--scenario", sc, "--json", "--log", str(log)]) == 0
    m = json.loads(capsys.readouterr().out)
    assert m["safety_stop"] is True and m["duration_limited"] is False and not m["reached"]
    # Scored from the log alone: the mode column leaves auto mid-route, the same verdict.
    assert main(["sim", "--scenario", sc, "--json", "--score-log", str(log)]) == 0
    assert json.loads(capsys.readouterr().out) == m
    assert main(["sim", "--scenario", sc, "--score-log", str(log)]) == 0
    assert "safety stop" in capsys.readouterr().out


@pytest.mark.parametrize(
    "command",
    [["sim"], ["bench", "controllers"], ["demo"]],
    ids=["sim", "bench", "demo"],
)
def test_plot_naming_an_existing_file_is_a_one_line_error(tmp_path, capsys, command):
    target = tmp_path / "figures.png"
    target.write_bytes(b"not a directory")
    assert main([*command, "--plot", str(target)]) == 2
    cap = capsys.readouterr()
    err = cap.err.strip()
    assert "\n" not in err and str(target) in err and "not a directory" in err
    assert "Traceback" not in cap.err and cap.out == ""  # nothing ran
    assert target.read_bytes() == b"not a directory"


def test_plot_under_a_file_is_a_one_line_error(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("x")
    assert main(["sim", "--plot", str(f / "sub")]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "is not a directory" in err


def test_the_packaged_default_scenario_names_the_helmsman(capsys):
    # The README says so: `altar sim` without --scenario runs the worksheets' law.
    assert main(["sim"]) == 0
    assert "seed-route-full: controller helmsman" in capsys.readouterr().out
    readme = " ".join((Path(__file__).resolve().parents[2] / "README.md").read_text().split())
    assert "`altar sim` with no `--scenario` runs `seed-route-full` with the helmsman" in readme
