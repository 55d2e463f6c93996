"""`altar robot --config` records by default into logs/ (the hardware launcher against the
device emulators, as tests/runtime/test_hardware_launch.py runs it)."""

from __future__ import annotations

import asyncio
import contextlib
import os
import signal
import sys
import time

from altar.client import MccClient
from altar.recorder.reader import read_log
from altar.recorder.replay import replay
from altar.sim.emulated_hardware import emulated_hardware
from altar.sim.scenario import parse_scenario
from altar.sim.world import World


def test_hardware_runs_are_recorded_by_default_with_the_configuration(tmp_path):
    sc = parse_scenario({"origin": {"lat": 57.0147, "lon": 9.986}, "waypoints": [[0, 0], [10, 0]]})
    world = World(sc)

    async def main():
        async with emulated_hardware(world, tmp_path) as hw:
            config = hw.config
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
                lines = []
                deadline = time.monotonic() + 30
                while not (lines and b"MCC port open" in lines[-1]) and time.monotonic() < deadline:
                    lines.append(await asyncio.wait_for(proc.stdout.readline(), 30))
                    assert lines[-1], (await proc.stderr.read()).decode()
                mcc_port = int(lines[-1].decode().rsplit(":", 1)[1])
                c = await MccClient.connect("127.0.0.1", mcc_port)
                assert await c.get_mode() == 2
                await c.drive(0.3, 0.0)
                await asyncio.sleep(1.0)
                await c.close()
                os.killpg(proc.pid, signal.SIGTERM)
                assert await asyncio.wait_for(proc.wait(), 15) == 0
            finally:
                if proc.returncode is None:
                    with contextlib.suppress(ProcessLookupError):
                        os.killpg(proc.pid, signal.SIGKILL)
                    await proc.wait()
        return [line.decode() for line in lines]

    lines = asyncio.run(main())
    files = list((tmp_path / "logs").glob("*.mcap"))
    assert len(files) == 1
    assert any(f"recording into {files[0]}" in line for line in lines)
    log = read_log(files[0])
    assert not log.truncated  # SIGTERM: the file was finished
    assert log.schema_names["/gps/fix"] == "foxglove.LocationFix" and log.counts["/gps/fix"] > 10
    assert "robot.toml" in log.attachments and log.meta("altar.run")["source"] == "robot"
    assert any(c["request"] == "SetDifferential" for c in log.topic("/mcc/command"))
    report = replay(log)
    assert report.cycles > 20 and report.identical == report.cycles
