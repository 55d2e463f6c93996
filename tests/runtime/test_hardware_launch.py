"""`altar robot --config robot.toml` (the real-hardware launcher) against the device emulators:
serial ports are the emulators' ptys, the robuBOX is the emulator on loopback UDP."""

from __future__ import annotations

import asyncio
import contextlib
import os
import re
import signal
import sys
import time

import pytest

from altar.client import MccClient
from altar.estimation.clock import wrap_day
from altar.protocol import PoseStatus, SensorId
from altar.sim.emulated_hardware import emulated_hardware
from altar.sim.scenario import parse_scenario
from altar.sim.world import World


def test_hardware_launcher_reads_real_drivers_and_serves_the_mcc(tmp_path):
    sc = parse_scenario({"origin": {"lat": 57.0147, "lon": 9.986}, "waypoints": [[0, 0], [10, 0]]})
    world = World(sc)

    async def main():
        async with emulated_hardware(world, tmp_path) as hw:
            config, t0 = hw.config, hw.t0_monotonic_s
            proc = await asyncio.create_subprocess_exec(
                sys.executable,
                "-m",
                "altar",
                "robot",
                "--config",
                str(config),
                stdout=asyncio.subprocess.PIPE,
                stderr=asyncio.subprocess.PIPE,
                start_new_session=True,
            )
            try:
                line = b""
                deadline = time.monotonic() + 30
                while b"MCC port open" not in line and time.monotonic() < deadline:
                    line = await asyncio.wait_for(proc.stdout.readline(), 30)
                    assert line, (await proc.stderr.read()).decode()
                mcc_port = int(line.decode().rsplit(":", 1)[1])
                c = await MccClient.connect("127.0.0.1", mcc_port)
                assert await c.get_mode() == 2
                await c.subscribe(SensorId.POSE, hz=5)

                async def pose():
                    async for item in c.statuses():
                        if isinstance(item.status, PoseStatus):
                            return item.status

                p = await asyncio.wait_for(pose(), 10)
                assert abs(p.lat_deg - 57.0147) < 1e-5 and p.position_mode == 3
                # The emulator's UTC is 10:00 at this process's t0: the system clock's offset from
                # that GPS time is known here, and the launcher must log it once the chain settles.
                expected = wrap_day(time.time() - (time.monotonic() - t0) - 10 * 3600.0)
                logged = None
                deadline = time.monotonic() + 20
                while logged is None and time.monotonic() < deadline:
                    err = await asyncio.wait_for(proc.stderr.readline(), 20)
                    assert err, "the launcher exited"
                    m = re.search(rb"system clock is ([+-][0-9.]+) s off GPS time", err)
                    logged = float(m.group(1)) if m else None
                assert logged == pytest.approx(expected, abs=0.15)
                await c.close()
                os.killpg(proc.pid, signal.SIGTERM)
                assert await asyncio.wait_for(proc.wait(), 15) == 0
            finally:
                if proc.returncode is None:
                    with contextlib.suppress(ProcessLookupError):
                        os.killpg(proc.pid, signal.SIGKILL)
                    await proc.wait()

    asyncio.run(main())
