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
    assert r.calibration_path == EXAMPLE.parent / "calibration.toml"
    assert (r.listen_host, r.listen_port) == ("127.0.0.1", 7310)


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ('[gps]\nport="a"\nbaud=1\n[compass]\nport="b"\n', "gps.baud: unknown key"),
        ("[gsp]\n", "gsp: unknown section"),
        ('[gps]\nport="a"\n', "compass.port: is required"),
        ('[gps]\nport="a"\n[compass]\nport="b"\n[controller]\nrtk_loss="halt"\n', "rtk_loss"),
        ('[gps]\nport="a"\n[compass]\nport="b"\n[controller]\nspeed_scale=2\n', "speed_scale"),
        ('[gps]\nport="a"\n[compass]\nport="b"\n[server]\nlisten="nowhere"\n', "server.listen"),
    ],
)
def test_bad_configs_are_named(tmp_path, text, needle):
    p = tmp_path / "robot.toml"
    p.write_text(text)
    with pytest.raises(ConfigError, match=needle):
        load_robot_config(p)
