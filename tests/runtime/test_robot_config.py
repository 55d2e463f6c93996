"""robot.toml: the shipped example parses; bad keys and values are named."""

from __future__ import annotations

from pathlib import Path

import pytest

from altar.runtime.config import ConfigError, load_robot_config

EXAMPLE = Path(__file__).resolve().parents[2] / "docs" / "robot.example.toml"


def test_example_config_parses():
    c = load_robot_config(EXAMPLE)
    assert c.gps.port == "/dev/ttyUSB0" and c.gps.baudrate == 115200 and c.mb100_port == "A"
    assert c.compass.baudrate == 19200
    assert c.base_host == "192.168.0.2" and c.base_port == 60000
    r = c.runtime
    assert r.planner.origin == (57.0147, 9.986) and r.antenna_m == (-0.5, 0.3)
    assert r.vehicle.wheel_factor == 1.3 and r.failsafe.rtk_loss == "stop"
    # Not set in the example: the launcher puts it into the state directory (robot_cmd).
    assert r.calibration_path is None
    assert (r.listen_host, r.listen_port) == ("127.0.0.1", 7310)


#: The smallest valid robot.toml: both serial ports and the antenna position.
MINIMAL = '[gps]\nport="a"\n[compass]\nport="b"\n[vehicle]\nantenna_m=[-0.5, 0.3]\n'
PORTS = '[gps]\nport="a"\n[compass]\nport="b"\n'
ANTENNA = "[vehicle]\nantenna_m=[0.0, 0.0]\n"


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ('[gps]\nport="a"\nbaud=1\n[compass]\nport="b"\n', "gps.baud: unknown key"),
        ("[gsp]\n", "gsp: unknown section"),
        ('[gps]\nport="a"\n' + ANTENNA, "compass.port: is required"),
        (PORTS + ANTENNA + '[controller]\nrtk_loss="halt"\n', "rtk_loss"),
        (PORTS + ANTENNA + "[controller]\nspeed_scale=2\n", "speed_scale"),
        (PORTS + ANTENNA + '[server]\nlisten="nowhere"\n', "server.listen"),
        (PORTS, "vehicle.antenna_m: is required"),
        (PORTS + "[vehicle]\n", "vehicle.antenna_m: is required"),
        (PORTS + "[vehicle]\nantenna_m=[0.1]\n", "vehicle.antenna_m: must be"),
        (PORTS + '[vehicle]\nantenna_m=["a", 0]\n', "vehicle.antenna_m: must be"),
        (PORTS + "[vehicle]\nantenna_m=0.3\n", "vehicle.antenna_m"),
        (PORTS + ANTENNA + '[controller]\nestimator="kalman"\n', "controller.estimator"),
        (PORTS + ANTENNA + "[controller]\nestimator=1\n", "controller.estimator"),
    ],
)
def test_bad_configs_are_named(tmp_path, text, needle):
    p = tmp_path / "robot.toml"
    p.write_text(text)
    with pytest.raises(ConfigError, match=needle):
        load_robot_config(p)


def test_missing_antenna_is_a_startup_error_naming_the_key(tmp_path, capsys):
    # `altar robot --config` stops before touching a device: one line, exit 2.
    from altar.cli import main

    p = tmp_path / "robot.toml"
    p.write_text(PORTS)
    assert main(["robot", "--config", str(p)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "vehicle.antenna_m: is required" in err[0]


def test_antenna_is_read_as_given(tmp_path):
    p = tmp_path / "robot.toml"
    p.write_text(MINIMAL)
    assert load_robot_config(p).runtime.antenna_m == (-0.5, 0.3)


@pytest.mark.parametrize(
    ("controller", "estimator", "expected"),
    [
        ("default", None, "FusionEstimator"),
        ("default", "passthrough", "PassthroughEstimator"),
        ("helmsman", None, "PassthroughEstimator"),
        ("helmsman", "fusion", "FusionEstimator"),
    ],
)
def test_estimator_is_chosen_by_the_config(tmp_path, controller, estimator, expected):
    from altar.runtime.runtime import default_estimator

    line = f'estimator = "{estimator}"\n' if estimator else ""
    p = tmp_path / "robot.toml"
    p.write_text(MINIMAL + f'[controller]\nname = "{controller}"\n{line}')
    r = load_robot_config(p).runtime
    assert r.estimator == estimator
    est = default_estimator(r.controller, r)
    assert type(est).__name__ == expected
    if expected == "FusionEstimator":  # built from the configured lever arm
        assert est.params.antenna_m == (-0.5, 0.3)
