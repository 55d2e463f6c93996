"""Scenario files: every key, strict validation with errors naming file and key."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from altar.cli import main
from altar.sim.scenario import (
    ScenarioError,
    builtin_scenario,
    load_scenario,
    parse_scenario,
    scenario_files,
)

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"

FULL = """
name = "every-key"
origin = { lat = 57.0147, lon = 9.9860 }
waypoints = [[0, 0], [20, 0], [20, 20]]
start = { x = 1.0, y = -0.5, heading_deg = 10.0 }
speed_scale = 0.8
controller = "helmsman"
duration_limit_s = 120
seed = 5

[sensors]
gps_rate_hz = 10
gps_noise_m = 0.01
rtk_base_m = 500.0
gps_antenna_m = [-0.5, 0.3]
gps_latency_s = 0.05
gps_outages = [[30.0, 31.5]]
rtk_float = [[40.0, 45.0]]
mag_rate_hz = 20
mag_noise_deg = 0.5
mag_bias_deg = 2.0
mag_mount_deg = 4.0
degauss = { period_s = 3.0, duration_s = 0.2, amplitude_deg = 12.0 }
mag_outages = [[50.0, 50.8]]
odo_noise_mps = 0.02

[vehicle]
yaw_slip = 0.25
wheel_factor = 1.3
"""


def _write(tmp_path, text):
    p = tmp_path / "s.toml"
    p.write_text(text)
    return p


def test_every_key_is_read(tmp_path):
    s = load_scenario(_write(tmp_path, FULL))
    assert s.name == "every-key" and s.origin == (57.0147, 9.986)
    assert s.start.x_m == 1.0 and s.start.heading_deg == 10.0
    assert s.speed_scale == 0.8 and s.controller == "helmsman" and s.seed == 5
    ss = s.sensors
    assert ss.gps_rate_hz == 10 and ss.rtk_base_m == 500 and ss.gps_antenna_m == (-0.5, 0.3)
    assert ss.gps_outages == ((30.0, 31.5),) and ss.rtk_float == ((40.0, 45.0),)
    assert ss.degauss is not None and ss.degauss.amplitude_deg == 12.0
    assert ss.mag_outages == ((50.0, 50.8),) and ss.odo_noise_mps == 0.02
    assert ss.mag_mount_deg == 4.0 and s.vehicle.yaw_slip == 0.25


def test_defaults_are_ideal_and_start_faces_the_second_waypoint(tmp_path):
    s = load_scenario(_write(tmp_path, "waypoints = [[0, 0], [0, 10]]\n"))
    assert s.sensors.gps_noise_m == 0 and s.sensors.degauss is None and s.sensors.gps_rate_hz == 20
    assert s.start.heading_deg == pytest.approx(90.0)
    assert s.controller == "default" and s.speed_scale == 1.0


def test_waypoints_geo_default_origin_to_first(tmp_path):
    s = load_scenario(_write(tmp_path, "waypoints_geo = [[57.0147, 9.9860], [57.0148, 9.9860]]\n"))
    assert s.origin == (57.0147, 9.986)
    assert s.waypoints[0] == pytest.approx((0.0, 0.0), abs=1e-6)
    assert s.waypoints[1][1] == pytest.approx(11.15, abs=0.05)


@pytest.mark.parametrize(
    ("text", "key", "problem"),
    [
        (
            "waypoints = [[0,0],[1,0]]\n[sensors]\ngps_nosie_m = 0.1\n",
            "sensors.gps_nosie_m",
            "unknown key",
        ),
        ("waypoints = [[0,0],[1,0]]\nspeed = 1\n", "speed", "unknown key"),
        ("waypoints = [[0,0],[1,0]]\nspeed_scale = 1.5\n", "speed_scale", "(0, 1]"),
        ("waypoints = [[0,0]]\n", "waypoints", "at least two"),
        ("waypoints = [[0,0],[1]]\n", "waypoints[1]", "pair"),
        (
            "waypoints = [[0,0],[1,0]]\n[sensors]\ngps_rate_hz = 0\n",
            "sensors.gps_rate_hz",
            "(0, 100]",
        ),
        (
            "waypoints = [[0,0],[1,0]]\n[sensors]\ngps_outages = [[3, 1]]\n",
            "sensors.gps_outages[0]",
            "before",
        ),
        ("waypoints = [[0,0],[1,0]]\n[vehicle]\nyaw_slip = 1.2\n", "vehicle.yaw_slip", "[0, 1)"),
        ("waypoints = [[0,0],[1,0]]\nseed = 1.5\n", "seed", "integer"),
        (
            "waypoints = [[0,0],[1,0]]\n[sensors.degauss]\nperiod = 3\n",
            "sensors.degauss.period",
            "unknown",
        ),
        ("waypoints = [[0,0],[1,0]]\norigin = { lat = 95, lon = 0 }\n", "origin.lat", "[-80, 84]"),
        ("waypoints = [[0,0],[1,0]]\nname = [\n", "-", "not valid TOML"),
    ],
)
def test_bad_scenarios_name_file_key_and_problem(tmp_path, text, key, problem):
    p = _write(tmp_path, text)
    with pytest.raises(ScenarioError) as e:
        load_scenario(p)
    assert e.value.key == key
    assert problem in e.value.problem
    assert str(e.value).startswith(f"{p}: {key}: ")


def test_cli_bad_scenario_exits_2_with_one_line(tmp_path, capsys):
    p = _write(tmp_path, "waypoints = [[0,0],[1,0]]\n[sensors]\ngps_nosie_m = 0.1\n")
    assert main(["sim", "--scenario", str(p)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(p) in err[0] and "sensors.gps_nosie_m" in err[0]
    assert main(["sim", "--scenario", str(tmp_path / "missing.toml")]) == 2
    assert "cannot read" in capsys.readouterr().err
    assert main(["sim", "--controller", "nope"]) == 2
    assert "unknown controller 'nope'" in capsys.readouterr().err


def test_public_scenarios_parse_and_builtins_match():
    for path in scenario_files(SCENARIOS):
        s = load_scenario(path)
        assert s.waypoints and math.isfinite(s.duration_limit_s)
        assert builtin_scenario(path.stem).waypoints == s.waypoints


def test_parse_rejects_non_tables():
    with pytest.raises(ScenarioError, match="sensors: must be a table"):
        parse_scenario({"waypoints": [[0, 0], [1, 0]], "sensors": 3})
