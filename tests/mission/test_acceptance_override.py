"""The acceptance harness without robots: --override merging and validation, the worlds as run,
and table 8.1 side by side."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

from altar.cli import main
from altar.mission import acceptance
from altar.mission.override import OverrideError, deep_merge, read_override
from altar.mission.records import TestRecord
from altar.mission.table81 import format_table, requirements
from altar.sim.scenario import parse_scenario


def test_deep_merge_merges_tables_key_by_key_and_replaces_the_rest():
    base = {"name": "x", "sensors": {"gps_noise_m": 0.01, "degauss": {"period_s": 3.0}}}
    over = {"sensors": {"degauss": {"amplitude_deg": 5.0}, "gps_antenna_m": [0.1, 0.2]}}
    assert deep_merge(base, over) == {
        "name": "x",
        "sensors": {
            "gps_noise_m": 0.01,
            "degauss": {"period_s": 3.0, "amplitude_deg": 5.0},
            "gps_antenna_m": [0.1, 0.2],
        },
    }
    assert base["sensors"]["degauss"] == {"period_s": 3.0}  # the input is left alone


def test_worlds_merge_the_override_into_both_tests(tmp_path):
    over = tmp_path / "over.toml"
    over.write_text(
        "[sensors]\ngps_clock_offset_s = 3600.3\ngps_antenna_m = [-0.5, 0.3]\n"
        "[vehicle]\nyaw_slip = 0.1\n[robot]\ngps_antenna_m = [-0.52, 0.32]\n"
    )
    worlds = acceptance.worlds(over)
    assert set(worlds) == {"test1", "test2"}
    for w in worlds.values():
        sc = w.scenario
        assert sc.sensors.gps_clock_offset_s == 3600.3
        assert sc.vehicle.yaw_slip == 0.1
        assert sc.robot.gps_antenna_m == (-0.52, 0.32)
        # The world as run is written out and replays to the same scenario.
        assert parse_scenario(tomllib.loads(w.text), sc.source) == sc
    # Keys the override does not name keep the scenario's values.
    t1 = worlds["test1"].scenario
    assert t1.sensors.gps_noise_m == 0.01 and t1.sensors.degauss is not None
    assert t1.speed_scale == 0.5 and len(t1.waypoints) == 5


def test_without_override_the_worlds_are_the_packaged_scenarios():
    from altar.sim.scenario import builtin_scenario

    for test, name in acceptance.TESTS:
        w = acceptance.worlds()[test]
        assert w.scenario == builtin_scenario(name)


@pytest.mark.parametrize(
    ("text", "key"),
    [
        ("[sensors]\ngps_clok_offset_s = 1.0\n", "sensors.gps_clok_offset_s"),
        ("[robot]\nestimator = 'kalman'\n", "robot.estimator"),
        ("[vehicle]\nyaw_slip = 2.0\n", "vehicle.yaw_slip"),
        ("waypoints = [[0, 0], [1, 0]]\n", "waypoints"),
        ("sensors = 3\n", "sensors"),
    ],
)
def test_a_bad_override_key_is_one_line_naming_it_and_nothing_starts(
    tmp_path, capsys, monkeypatch, text, key
):
    def no_robot(*args, **kwargs):
        raise AssertionError("a robot was started")

    monkeypatch.setattr(acceptance, "robot_process", no_robot)
    over = tmp_path / "over.toml"
    over.write_text(text)
    out = tmp_path / "out"
    assert main(["acceptance", "--override", str(over), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and key in err and str(over) in err
    assert not out.exists()


def test_override_file_problems(tmp_path):
    with pytest.raises(OverrideError, match="cannot read"):
        read_override(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[sensors\n")
    with pytest.raises(OverrideError, match="not valid TOML"):
        read_override(bad)


def test_an_unknown_controller_is_a_usage_error(capsys):
    assert main(["acceptance", "--controller", "nope"]) == 2
    assert "nope" in capsys.readouterr().err


def _record(name: str, max_xte: float, stop: float, scenario) -> TestRecord:
    r = TestRecord(name, scenario, "x")
    r.metrics = {
        "max_xte_m": max_xte,
        "settled_max_xte_m": max_xte / 2,
        "stop_error_m": stop,
        "wheel_reversals": 0,
        "safety_stop": False,
        "segments": [{"segment": 0, "acquired": True}],
    }
    r.antenna_steered = False
    r.waypoints_sent = r.waypoints_read_back = [(57.0, 9.9), (57.1, 9.9)]
    r.read_back_after_clear = 0
    for s in ("gps", "battery", "differential"):
        r.view.counts[s] = 11
        r.view.first_wall[s] = 0.0
    r.view.last_wall.update({"gps": 0.2, "battery": 2.0, "differential": 0.2})
    return r


def test_table_8_1_side_by_side():
    sc = acceptance.worlds()["test2"].scenario
    helmsman = requirements(_record("test 1", 0.5, 0.01, sc), _record("test 2", 0.05, 0.02, sc), 5)
    default = requirements(_record("test 1", 0.05, 0.01, sc), _record("test 2", 0.04, 0.01, sc), 5)
    text = format_table({"helmsman": helmsman, "default": default})
    lines = text.splitlines()
    header = next(line for line in lines if line.startswith("req"))
    assert header.index("helmsman") < header.index("default")
    r1 = next(line for line in lines if line.startswith("r.1"))
    assert r1.split("segment.")[1].split() == ["Not", "fulfilled", "Fulfilled"]
    assert "helmsman, test 1: 500 mm at the true centre, settled 250 mm" in text
    assert "default, test 2: 40 mm at the true centre, settled 20 mm" in text
    c3 = next(line for line in lines if line.startswith("c.3"))
    assert c3.split("periodic.")[1].split() == ["Fulfilled", "Fulfilled"]
    # One controller: one status column, the measured lines unlabelled.
    single = format_table({"default": default})
    assert "     test 1: 50 mm" in single and "default, test" not in single


def test_the_harness_is_a_mission_client_outside_runtime():
    root = Path(acceptance.__file__).resolve().parents[1]
    assert not (root / "runtime" / "acceptance.py").exists()
