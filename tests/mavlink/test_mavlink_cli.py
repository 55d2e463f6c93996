"""`altar robot --mavlink` as a process, and one control rule across both protocols."""

from __future__ import annotations

import asyncio
import os
import signal
import subprocess
import sys
import time

from conftest import Gcs, mavlink_port, mavlink_robot
from pymavlink.dialects.v20 import common as mav

from altar.client import CommandRefused, MccClient


def test_altar_robot_mavlink_process_answers_a_ground_station_and_stops_on_sigterm():
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "altar",
            "robot",
            "--listen",
            "127.0.0.1:0",
            "--calibrated",
            "--mavlink",
            "udpin:127.0.0.1:0",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        start_new_session=True,
    )
    try:
        line = ""
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and "MAVLink on" not in line:
            line = proc.stdout.readline().decode()
        assert "MAVLink on udpin:127.0.0.1:" in line, proc.stderr.read().decode()
        port = int(line.strip().rsplit(":", 1)[1])

        async def probe():
            g = Gcs(port)
            g.heartbeat()
            hb = await g.wait_for("HEARTBEAT", timeout=10)
            g.close()
            return hb

        hb = asyncio.run(probe())
        assert hb.type == mav.MAV_TYPE_GROUND_ROVER
        os.killpg(proc.pid, signal.SIGTERM)
        assert proc.wait(timeout=15) == 0
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


def test_one_control_rule_across_the_altar_protocol_and_mavlink():
    async def main():
        async with mavlink_robot() as robot:
            g = Gcs(mavlink_port(robot))
            g.heartbeat()
            mcc = await MccClient.connect("127.0.0.1", robot.port)
            await mcc.set_mode(2)  # the ALTAR client takes control (and arms implicitly)
            armed_by_altar = robot.runtime.session.armed
            denied = await g.set_mode(4)
            terminated = await g.command(mav.MAV_CMD_DO_FLIGHTTERMINATION, 1)  # Abort: anyone
            disarmed = not robot.runtime.session.armed
            await mcc.close()
            robot.runtime.session.release_control()
            took = await g.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
            mcc2 = await MccClient.connect("127.0.0.1", robot.port)
            try:
                await mcc2.set_mode(2)
                refused = None
            except CommandRefused as e:
                refused = e
            await mcc2.abort()  # Abort from the ALTAR side: always accepted
            await mcc2.close()
            g.close()
        return armed_by_altar, denied, terminated, disarmed, took, refused

    armed_by_altar, denied, terminated, disarmed, took, refused = asyncio.run(main())
    assert armed_by_altar and denied == mav.MAV_RESULT_DENIED
    assert terminated == mav.MAV_RESULT_ACCEPTED and disarmed
    assert took == mav.MAV_RESULT_ACCEPTED
    assert refused is not None and refused.code == 0x05  # the ground station holds control
