"""`altar robot` (simulated): every byte path — MB100 and OS5000 over ptys, robuBOX over UDP."""

from __future__ import annotations

import asyncio
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from altar.client import MccClient
from altar.estimation.calibration import parse_calibration
from altar.estimation.clock import wrap_day
from altar.geo import LocalFrame
from altar.protocol import (
    DiagnosticsFlag,
    DiagnosticsStatus,
    GuidanceFlag,
    GuidanceStatus,
    SensorId,
)
from altar.runtime.simulated import SimulatedRobot, SimulatedRobotOptions
from altar.sim.metrics import score
from altar.sim.scenario import load_scenario, parse_scenario
from altar.sim.trajectory import Trajectory

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"
SCALE = 5.0  # pty-based: at most 5×


async def _guidance(c, pred, timeout):
    async def first():
        async for item in c.statuses():
            if isinstance(item.status, GuidanceStatus) and pred(item.status):
                return item.status
        return None

    return await asyncio.wait_for(first(), timeout)


def test_route_through_ptys_and_udp_logs_the_true_trajectory(tmp_path):
    sc = load_scenario(SCENARIOS / "acceptance-test2.toml")  # facing away: a 180° turn
    log = tmp_path / "true.csv"

    async def main():
        robot = SimulatedRobot(
            SimulatedRobotOptions(
                sc, time_scale=SCALE, listen_port=0, calibrated=True, log_path=log
            )
        )
        await robot.start()
        try:
            c = await MccClient.connect("127.0.0.1", robot.port)
            await c.subscribe(SensorId.GUIDANCE, hz=10)
            frame = LocalFrame.at(*sc.origin)
            for x, y in sc.waypoints:
                await c.add_waypoint(*frame.to_latlon(x, y))
            await c.set_mode(1)
            await _guidance(c, lambda g: g.flags & GuidanceFlag.ROUTE_ACTIVE, 5)
            await _guidance(c, lambda g: not g.flags & GuidanceFlag.ROUTE_ACTIVE, 60 / SCALE + 5)
            await asyncio.sleep(1.0 / SCALE)
            await c.close()
            stats = (robot.gps_driver.status, robot.compass_driver.status)
        finally:
            await robot.stop()
        return stats

    gps, compass = asyncio.run(main())
    assert gps.sentences > 100 and gps.bad_sentences == 0
    assert compass.sentences > 100 and compass.bad_sentences == 0
    tr = Trajectory.read_csv(log)
    m = score(tr, sc.waypoints, 1e9).metrics
    assert m["wheel_reversals"] == 0 and m["reverse_s"] == 0.0
    assert m["stop_error_m"] is not None and m["stop_error_m"] <= 0.055
    assert tr.t[1] - tr.t[0] == pytest.approx(0.01)


def test_a_robot_clock_an_hour_off_gps_time_drives_the_route_to_the_end():
    # The robot's clock is 3600.3 s ahead of GPS time (no NTP in the field), fixes arrive 50 ms
    # late plus up to 20 ms of jitter, and the antenna is configured 2 cm off: the MB100 emulator
    # writes true UTC, the chain learns the offset from the arrivals and drives to the end.
    sc = parse_scenario(
        {
            "origin": {"lat": 57.0147, "lon": 9.986},
            "waypoints": [[0, 0], [8, 0]],
            "sensors": {
                "gps_clock_offset_s": 3600.3,
                "gps_latency_s": 0.05,
                "gps_latency_jitter_s": 0.02,
                "gps_antenna_m": [-0.5, 0.3],
            },
            "robot": {"gps_antenna_m": [-0.5, 0.32]},
        }
    )

    async def main():
        robot = SimulatedRobot(
            SimulatedRobotOptions(sc, time_scale=SCALE, listen_port=0, calibrated=True)
        )
        arrivals: list[float] = []
        robot.runtime.topics.gps_position.subscribe(
            lambda g: arrivals.append(wrap_day(g.t_rx_s - g.t_gps_s))
        )
        await robot.start()
        try:
            assert robot.config.antenna_m == (-0.5, 0.32)  # configured, not the truth
            c = await MccClient.connect("127.0.0.1", robot.port)
            errors: list[int] = []

            async def collect():
                async for code in c.system_errors():
                    errors.append(code)

            collector = asyncio.create_task(collect())
            await c.subscribe(SensorId.GUIDANCE, hz=10)
            frame = LocalFrame.at(*sc.origin)
            for x, y in sc.waypoints:
                await c.add_waypoint(*frame.to_latlon(x, y))
            await c.set_mode(1)
            await _guidance(c, lambda g: g.flags & GuidanceFlag.ROUTE_ACTIVE, 5)
            done = await _guidance(
                c, lambda g: not g.flags & GuidanceFlag.ROUTE_ACTIVE, 60 / SCALE + 5
            )
            await c.subscribe(SensorId.DIAGNOSTICS, hz=10)
            diag = await _first(c, DiagnosticsStatus, 5)
            await c.close()
            collector.cancel()
        finally:
            await robot.stop()
        return done, diag, errors, arrivals, robot.gps_emulator.device.utc_at_t0_s

    done, diag, errors, arrivals, epoch = asyncio.run(main())
    # The receiver's epoch puts GPS time 3600.3 s behind the robot's clock (22:59:59.7 at t = 0,
    # so the UTC of day wraps at midnight a second later).
    assert epoch == pytest.approx(86400.0 - 3600.3)
    assert min(arrivals) == pytest.approx(3600.3 + 0.05, abs=0.06)
    assert max(arrivals) - min(arrivals) < 0.2
    # Reached the end in auto, no heading-lost stop, no safety stop.
    assert done.mode == 1 and not done.flags & GuidanceFlag.SAFETY_STOP
    assert 0x05 not in errors and 0x08 not in errors
    assert diag.flags & DiagnosticsFlag.CLOCK_SETTLED
    assert diag.clock_offset_s == pytest.approx(3600.3, abs=0.1)
    # The latency the robot sees: the world's 50 ms plus up to a control tick of delivery delay.
    assert 0.04 <= diag.gps_latency_s <= 0.15


async def _first(c, cls, timeout):
    async def first():
        async for item in c.statuses():
            if isinstance(item.status, cls):
                return item.status
        return None

    return await asyncio.wait_for(first(), timeout)


def test_calibration_mode_over_the_byte_path_finds_the_mounting_offset(tmp_path):
    sc = parse_scenario(
        {
            "waypoints": [[0, 0], [100, 0]],
            "origin": {"lat": 57.0147, "lon": 9.986},
            "sensors": {"mag_mount_deg": 6.0, "mag_noise_deg": 0.3},
        }
    )
    cal_file = tmp_path / "calibration.toml"

    async def main():
        robot = SimulatedRobot(
            SimulatedRobotOptions(sc, time_scale=SCALE, listen_port=0, calibration_path=cal_file)
        )
        await robot.start()
        try:
            c = await MccClient.connect("127.0.0.1", robot.port)
            await c.subscribe(SensorId.GUIDANCE, hz=10)
            from altar.client import CommandRefused

            with pytest.raises(CommandRefused):
                await c.set_mode(1)  # uncalibrated: refused
            await c.set_mode(3)
            deadline = time.monotonic() + 20 / SCALE + 5
            while time.monotonic() < deadline:
                await c.drive(2.3, 0.0)
                await asyncio.sleep(0.02)
                if robot.runtime.controller.calibrated:
                    break
            g = await _guidance(c, lambda g: g.flags & GuidanceFlag.HEADING_CALIBRATED, 5)
            assert g.mode == 2  # the robot switched itself to manual
            await c.close()
        finally:
            await robot.stop()

    asyncio.run(main())
    cal = parse_calibration(cal_file.read_text())
    assert cal.heading_offset_deg == pytest.approx(6.0, abs=0.5)


def test_altar_robot_command_serves_and_stops_on_sigterm(tmp_path):
    port_line = None
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "altar",
            "robot",
            "--listen",
            "127.0.0.1:0",
            "--calibrated",
            "--time-scale",
            "2",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        start_new_session=True,
    )
    try:
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline:
            line = proc.stdout.readline().decode()
            if "MCC port open" in line:
                port_line = line
                break
        assert port_line is not None, proc.stderr.read().decode()
        port = int(port_line.rsplit(":", 1)[1])

        async def probe():
            c = await MccClient.connect("127.0.0.1", port)
            mode = await c.get_mode()
            await c.close()
            return mode

        assert asyncio.run(probe()) == 2
        os.killpg(proc.pid, signal.SIGTERM)
        assert proc.wait(timeout=10) == 0
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


def test_bad_time_scale_and_scenario_are_refused(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("waypoints = [[0,0],[1,0]]\nfoo = 1\n")
    r = subprocess.run(
        [sys.executable, "-m", "altar", "robot", "--scenario", str(bad)],
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert r.returncode == 2 and "foo" in r.stderr
    r = subprocess.run(
        [sys.executable, "-m", "altar", "robot", "--time-scale", "0"],
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert r.returncode == 2 and "time-scale" in r.stderr


def test_the_robot_is_configured_from_robot_and_the_world_from_the_truth():
    def robot_for(true_antenna, true_factor):
        sc = parse_scenario(
            {
                "origin": {"lat": 57.0147, "lon": 9.986},
                "waypoints": [[0, 0], [10, 0]],
                "sensors": {"gps_antenna_m": true_antenna},
                "vehicle": {"wheel_factor": true_factor},
                "robot": {
                    "gps_antenna_m": [-0.5, 0.3],
                    "wheel_factor": 1.3,
                    "estimator": "passthrough",
                },
            }
        )
        robot = SimulatedRobot(SimulatedRobotOptions(sc, listen_port=0))
        robot._tmp.cleanup()  # never started: nothing else to release
        return robot

    a = robot_for([-0.52, 0.33], 1.26)
    b = robot_for([-0.45, 0.25], 1.34)
    for r in (a, b):  # the chain's configuration does not move with the truth
        assert r.config.antenna_m == (-0.5, 0.3)
        assert r.config.vehicle.wheel_factor == 1.3 and r.config.estimator == "passthrough"
        assert type(r.runtime.controller.chain.estimator).__name__ == "PassthroughEstimator"
    # ... while the world and the emulated base do.
    assert a.world.scenario.sensors.gps_antenna_m == (-0.52, 0.33)
    assert a.base_emulator.config.base.wheel_factor == 1.26
    assert b.base_emulator.config.base.wheel_factor == 1.34
