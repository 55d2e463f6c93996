"""`altar robot` over mutual TLS: an MCC with a certificate works, one without cannot connect;
a non-loopback address without TLS is refused."""

from __future__ import annotations

import asyncio
import ssl
import subprocess
import sys

import pytest

from altar import tls
from altar.client import MccClient
from altar.runtime.inprocess import InProcessRobot
from altar.runtime.runtime import RuntimeConfig
from altar.sim.scenario import parse_scenario

SC = parse_scenario(
    {
        "origin": {"lat": 57.0147, "lon": 9.986},
        "waypoints": [[0, 0], [10, 0]],
        "controller": "helmsman",
    }
)


def test_robot_serves_only_certified_mccs(tmp_path):
    keys = tmp_path / "keys"
    tls.init_keys(keys)

    async def main():
        config = RuntimeConfig(tls_dir=keys)
        async with InProcessRobot(SC, time_scale=5.0, config=config) as robot:
            good = await MccClient.connect(
                "127.0.0.1",
                robot.port,
                ssl=tls.client_context(keys),
                server_hostname=tls.ROBOT_HOSTNAME,
            )
            assert await good.get_mode() == 2
            await good.close()
            no_cert = ssl.create_default_context(cafile=str(keys / "ca.crt"))
            no_cert.check_hostname = False
            with pytest.raises((ssl.SSLError, ConnectionError, OSError, asyncio.TimeoutError)):
                bad = await MccClient.connect(
                    "127.0.0.1", robot.port, ssl=no_cert, server_hostname=tls.ROBOT_HOSTNAME
                )
                await asyncio.wait_for(bad.get_mode(), 5)
            assert robot.runtime.controller.mode == 2

    asyncio.run(main())


def test_non_loopback_without_tls_is_refused(tmp_path):
    r = subprocess.run(
        [sys.executable, "-m", "altar", "robot", "--listen", "0.0.0.0:0"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 2 and "without TLS" in r.stderr
