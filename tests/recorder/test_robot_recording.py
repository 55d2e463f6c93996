"""`altar robot --record` on the simulated robot: a route driven over the real byte paths,
recorded, opened, replayed bit for bit; calibration mode replayed; a full disk survived."""

from __future__ import annotations

import asyncio
import errno
import io
import itertools
import os
import statistics
import time
from pathlib import Path

import pytest

from altar.client import MccClient
from altar.geo import LocalFrame
from altar.protocol import (
    DiagnosticsFlag,
    DiagnosticsStatus,
    GuidanceFlag,
    GuidanceStatus,
    SensorId,
)
from altar.protocol.codes import SystemErrorCode
from altar.recorder import schemas as ch
from altar.recorder.reader import read_log
from altar.recorder.replay import chain_inputs, replay
from altar.recorder.robot import RecordOptions, strip_secrets
from altar.runtime.simulated import SimulatedRobot, SimulatedRobotOptions
from altar.sim.scenario import parse_scenario

SCALE = 5.0  # pty-based, as tests/runtime/test_simulated_robot.py
SCENARIO = parse_scenario(
    {
        "name": "recorded-robot",
        "origin": {"lat": 57.0147, "lon": 9.986},
        "waypoints": [[0, 0], [10, 0], [10, 4]],
        "controller": "default",
    }
)


async def _guidance(c, pred, timeout):
    async def first():
        async for item in c.statuses():
            if isinstance(item.status, GuidanceStatus) and pred(item.status):
                return item.status
        return None

    return await asyncio.wait_for(first(), timeout)


@pytest.fixture(scope="module")
def route_run(tmp_path_factory):
    path = tmp_path_factory.mktemp("robot") / "route.mcap"

    async def main():
        robot = SimulatedRobot(
            SimulatedRobotOptions(
                SCENARIO,
                time_scale=SCALE,
                listen_port=0,
                calibrated=True,
                record=RecordOptions(path=path),
            )
        )
        await robot.start()
        try:
            c = await MccClient.connect("127.0.0.1", robot.port)
            await c.subscribe(SensorId.GUIDANCE, hz=10)
            frame = LocalFrame.at(*SCENARIO.origin)
            for x, y in SCENARIO.waypoints:
                await c.add_waypoint(*frame.to_latlon(x, y))
            await c.set_mode(1)
            await _guidance(c, lambda g: g.flags & GuidanceFlag.ROUTE_ACTIVE, 5)
            await _guidance(c, lambda g: not g.flags & GuidanceFlag.ROUTE_ACTIVE, 40 / SCALE + 5)
            await asyncio.sleep(0.5 / SCALE)
            await c.close()
        finally:
            await robot.stop()

    asyncio.run(main())
    return path


def test_the_driven_route_opens_with_location_fixes_at_the_gps_rate(route_run):
    log = read_log(route_run)
    assert not log.truncated
    counts = log.counts
    assert log.schema_names["/gps/fix"] == "foxglove.LocationFix"
    positions = [r for r in chain_inputs(log) if r["kind"] == "position"]
    assert counts["/gps/fix"] == len(positions) > 100  # every fix the chain got
    t = [m.log_time_ns / 1e9 for m in log.messages if m.topic == "/gps/fix"]
    gaps = [b - a for a, b in itertools.pairwise(t)]
    assert statistics.median(gaps) == pytest.approx(0.05, abs=0.01)  # the MB100's 20 Hz
    raw = [i for r in log.topic(ch.RAW.topic) for i in r["items"]]
    lines = [i[3] for i in raw if i[1] == "gps" and i[2] == "rx"]
    assert all(line.endswith("\n") for line in lines)
    assert sum(line.startswith("$PASHR,POS") for line in lines) >= counts["/gps/fix"]
    base = {i[2] for i in raw if i[1] == "base"}
    assert base == {"rx", "tx"}  # PURE telegrams both ways
    events = list(log.topic(ch.EVENT.topic))
    assert any(e["kind"] == "route" for e in events)
    assert any(e["kind"] == "mode" and e["mode"] == 1 for e in events)


def test_mcc_commands_are_recorded_with_the_peer(route_run):
    cmds = list(read_log(route_run).topic(ch.MCC.topic))
    kinds = [c["request"] for c in cmds]
    assert kinds.count("AddWaypoint") == 3 and "SetMode" in kinds
    assert all(c["peer"].startswith("127.0.0.1:") for c in cmds)
    set_mode = next(c for c in cmds if c["request"] == "SetMode")
    assert set_mode["fields"]["mode"] == 1 and set_mode["code"] == 0


def test_the_robot_run_replays_bit_for_bit(route_run):
    report = replay(read_log(route_run))
    assert report.cycles > 100
    assert report.identical == report.cycles
    auto = [c for c in read_log(route_run).topic(ch.COMMAND.topic) if c["mode"] == 1]
    assert len(auto) > 50 and max(abs(c["v_mps"]) for c in auto) > 0.5  # it really drove


def test_calibration_mode_manual_driving_and_the_dead_man_replay_identically(tmp_path):
    sc = parse_scenario(
        {
            "waypoints": [[0, 0], [100, 0]],
            "origin": {"lat": 57.0147, "lon": 9.986},
            "sensors": {"mag_mount_deg": 6.0, "mag_noise_deg": 0.3},
        }
    )
    path = tmp_path / "cal.mcap"

    async def main():
        robot = SimulatedRobot(
            SimulatedRobotOptions(
                sc,
                time_scale=SCALE,
                listen_port=0,
                calibration_path=tmp_path / "calibration.toml",
                record=RecordOptions(path=path),
            )
        )
        await robot.start()
        try:
            c = await MccClient.connect("127.0.0.1", robot.port)
            await c.set_mode(3)
            deadline = time.monotonic() + 20 / SCALE + 5
            while time.monotonic() < deadline and not robot.runtime.controller.calibrated:
                await c.drive(2.3, 0.0)
                await asyncio.sleep(0.02)
            assert robot.runtime.controller.calibrated
            await asyncio.sleep(1.0)  # no more Set differential: the dead-man zeroes it
            await c.close()
        finally:
            await robot.stop()

    asyncio.run(main())
    log = read_log(path)
    kinds = {r["kind"] for r in chain_inputs(log)}
    assert {"set_mode", "set_manual", "reset_estimator"} <= kinds
    zeros = [r for r in chain_inputs(log) if r["kind"] == "set_manual" and r["v_mps"] == 0.0]
    assert zeros  # the dead-man's zeroing is an input like any other
    report = replay(log)
    assert report.cycles > 50 and report.identical == report.cycles


class _FillingDisk(io.FileIO):
    """A real file that fails with ENOSPC once it holds `room` bytes."""

    room = 60_000

    def write(self, data):  # type: ignore[override]
        if self.tell() + len(data) > self.room:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return super().write(data)


def test_a_full_disk_sends_0x0b_and_the_robot_keeps_working(tmp_path):
    path = tmp_path / "full.mcap"

    async def main():
        robot = SimulatedRobot(
            SimulatedRobotOptions(
                SCENARIO,
                time_scale=SCALE,
                listen_port=0,
                calibrated=True,
                record=RecordOptions(path=path, opener=lambda p: _FillingDisk(p, "wb")),
            )
        )
        await robot.start()
        try:
            c = await MccClient.connect("127.0.0.1", robot.port)
            await c.subscribe(SensorId.GUIDANCE, hz=10)

            async def first_error():
                async for code in c.system_errors():
                    return code
                return None

            code = await asyncio.wait_for(first_error(), 20)
            cycles = robot.runtime.controller.cycles
            assert robot.recorder is not None and not robot.recorder.recording
            diag = await _diagnostics(c)  # Diagnostics says so too: bit1 clear
            assert diag is not None and not diag.flags & DiagnosticsFlag.RECORDING
            status = await _guidance(c, lambda g: True, 5)  # still answering
            await c.drive(0.5, 0.0)  # and still commanded
            await asyncio.sleep(0.5)
            assert robot.runtime.controller.cycles > cycles
            await c.close()
        finally:
            await robot.stop()
        return code, status

    code, status = asyncio.run(main())
    assert code == SystemErrorCode.RECORDER_STOPPED
    assert status is not None
    assert read_log(path).messages  # what was written before the disk filled is readable


async def _diagnostics(c):
    """The next status 0x15 an MCC client gets."""
    await c.subscribe(SensorId.DIAGNOSTICS, hz=10)

    async def first():
        async for item in c.statuses():
            if isinstance(item.status, DiagnosticsStatus):
                return item.status
        return None

    return await asyncio.wait_for(first(), 10)


@pytest.mark.parametrize("record", [True, False])
def test_diagnostics_flags_bit1_is_set_while_the_recorder_writes(tmp_path, record):
    async def main():
        options = RecordOptions(path=tmp_path / "r.mcap") if record else None
        robot = SimulatedRobot(
            SimulatedRobotOptions(
                SCENARIO, time_scale=SCALE, listen_port=0, calibrated=True, record=options
            )
        )
        await robot.start()
        try:
            c = await MccClient.connect("127.0.0.1", robot.port)
            diag = await _diagnostics(c)
            await c.close()
        finally:
            await robot.stop()
        after = robot.runtime.robot.diagnostics()  # the recorder closed with the robot
        return diag, after

    diag, after = asyncio.run(main())
    assert diag is not None
    assert bool(diag.flags & DiagnosticsFlag.RECORDING) == record
    assert not after.flags & DiagnosticsFlag.RECORDING


def test_secrets_are_stripped_from_the_attached_configuration():
    text = (
        '[ntrip]\nuser = "me"\npassword = "hunter2"\n'
        'caster = { host = "x", api_key = "k-123" }\n[server]\ntls = "keys"\n'
    )
    out = strip_secrets(text)
    assert "hunter2" not in out and "k-123" not in out
    assert 'user = "me"' in out and 'tls = "keys"' in out and 'host = "x"' in out


def test_record_options_are_checked(tmp_path):
    with pytest.raises(ValueError, match="record-keep"):
        RecordOptions(path=Path(tmp_path / "a.mcap"), keep=0)


def test_a_sigkilled_altar_robot_leaves_a_readable_replayable_recording(tmp_path):
    import signal
    import subprocess
    import sys

    path = tmp_path / "killed.mcap"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "altar.cli",
            "robot",
            "--calibrated",
            "--preload-route",
            "--listen",
            "127.0.0.1:0",
            "--time-scale",
            "5",
            "--record",
            str(path),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    try:
        assert proc.stdout is not None
        line = proc.stdout.readline()
        assert "MCC port open" in line
        time.sleep(2.0)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)
    log = read_log(path)
    assert log.truncated and log.counts["/gps/fix"] > 10
    report = replay(log)
    assert report.cycles > 20 and report.identical == report.cycles
