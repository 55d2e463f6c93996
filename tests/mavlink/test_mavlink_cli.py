"""`altar robot --mavlink` as a process, and one control rule across both protocols."""

from __future__ import annotations

import asyncio
import os
import signal
import socket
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


def test_udpout_and_tcpin_links_serve_ground_stations():
    from altar.mavlink.config import MavlinkConfig, parse_url

    listener = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    listener.bind(("127.0.0.1", 0))  # a ground station listening, as QGC does on 14550
    listener.setblocking(False)
    gcs_port = listener.getsockname()[1]
    config = MavlinkConfig(
        (parse_url(f"udpout:127.0.0.1:{gcs_port}"), parse_url("tcpin:127.0.0.1:0"))
    )

    async def main():
        async with mavlink_robot(mavlink=config) as robot:
            loop = asyncio.get_running_loop()
            codec = mav.MAVLink(None, 255, 190)
            got = []
            deadline = loop.time() + 10
            while loop.time() < deadline and not got:
                try:
                    data, robot_addr = listener.recvfrom(4096)
                    got = [m for m in codec.parse_buffer(data) or [] if m.get_type() == "HEARTBEAT"]
                except BlockingIOError:
                    await asyncio.sleep(0.01)
            # answer on the udpout link: a command comes back acknowledged
            listener.sendto(
                mav.MAVLink_command_long_message(1, 1, 512, 0, 148, 0, 0, 0, 0, 0, 0).pack(codec),
                robot_addr,
            )
            ack = None
            deadline = loop.time() + 10
            while loop.time() < deadline and ack is None:
                try:
                    data = listener.recv(4096)
                except BlockingIOError:
                    await asyncio.sleep(0.01)
                    continue
                for m in codec.parse_buffer(data) or []:
                    if m.get_type() == "COMMAND_ACK":
                        ack = m
            tcp_port = robot.runtime.mavlink.addresses[1][2]
            reader, writer = await asyncio.open_connection("127.0.0.1", tcp_port)
            tcodec = mav.MAVLink(None, 250, 190)
            writer.write(mav.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(tcodec))
            await writer.drain()
            tcp_hb = None
            deadline = loop.time() + 10
            while loop.time() < deadline and tcp_hb is None:
                data = await asyncio.wait_for(reader.read(4096), 10)
                for m in tcodec.parse_buffer(data) or []:
                    if m.get_type() == "HEARTBEAT":
                        tcp_hb = m
            writer.close()
        return got, ack, tcp_hb

    got, ack, tcp_hb = asyncio.run(main())
    listener.close()
    assert got and got[0].type == mav.MAV_TYPE_GROUND_ROVER
    assert ack is not None and ack.command == 512 and ack.result == mav.MAV_RESULT_ACCEPTED
    assert tcp_hb is not None and tcp_hb.autopilot == mav.MAV_AUTOPILOT_ARDUPILOTMEGA


def test_mission_current_and_items_reached_while_driving():
    from altar.geo import LocalFrame
    from altar.runtime.simulated import default_scenario

    sc = default_scenario()
    f = LocalFrame.at(*sc.origin)
    route = [(0.0, 0.0), (8.0, 0.0), (8.0, 4.0)]

    async def main():
        async with mavlink_robot(scenario=sc) as robot:
            g = Gcs(mavlink_port(robot))
            g.heartbeat()
            await g.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
            await g.upload([(16, 6, *f.to_latlon(x, y)) for x, y in route])
            g.send(mav.MAVLink_mission_set_current_message(1, 1, 3))
            set_to = await g.wait_for("MISSION_CURRENT", lambda m: m.seq == 3)
            g.send(mav.MAVLink_mission_set_current_message(1, 1, 1))
            await g.wait_for("MISSION_CURRENT", lambda m: m.seq == 2)
            mark = len(g.seen)
            assert await g.command(mav.MAV_CMD_MISSION_START) == mav.MAV_RESULT_ACCEPTED
            loop = asyncio.get_running_loop()
            deadline = loop.time() + 40
            while loop.time() < deadline:
                g.heartbeat()
                g._drain()
                reached = [m.seq for m in g.seen[mark:] if m.get_type() == "MISSION_ITEM_REACHED"]
                if 3 in reached:
                    break
                await asyncio.sleep(0.05)
            currents = [m.seq for m in g.seen[mark:] if m.get_type() == "MISSION_CURRENT"]
            g.close()
        return set_to, reached, currents

    set_to, reached, currents = asyncio.run(main())
    assert set_to.total == 4
    assert reached == [2, 3]  # item k reached when the cursor arrives at waypoint k − 1
    assert 3 in currents


def test_mavlink_upload_replaces_and_altar_add_appends_to_one_route():
    from altar.geo import LocalFrame
    from altar.runtime.simulated import default_scenario

    sc = default_scenario()
    f = LocalFrame.at(*sc.origin)

    async def main():
        async with mavlink_robot(scenario=sc) as robot:
            g = Gcs(mavlink_port(robot))
            g.heartbeat()
            mcc = await MccClient.connect("127.0.0.1", robot.port)
            await mcc.add_waypoint(*f.to_latlon(50.0, 50.0))  # replaced by the upload below
            robot.runtime.session.release_control()
            await g.upload([(16, 6, *f.to_latlon(0.0, 0.0)), (16, 6, *f.to_latlon(5.0, 0.0))])
            robot.runtime.session.release_control()
            await mcc.add_waypoint(*f.to_latlon(5.0, 5.0))  # appended
            altar_view = (await mcc.get_waypoints()).points
            mav_view = await g.download()
            await mcc.close()
            g.close()
        return altar_view, mav_view

    altar_view, mav_view = asyncio.run(main())
    assert len(altar_view) == 3 and len(mav_view) == 4  # MAVLink adds item 0, home
    for (a_lat, a_lon), (m_lat, m_lon) in zip(altar_view, mav_view[1:], strict=True):
        assert abs(a_lat - m_lat) < 1e-7 and abs(a_lon - m_lon) < 1e-7
    assert abs(altar_view[0][0] - f.to_latlon(0.0, 0.0)[0]) < 1e-7


def test_pymavlink_mavutil_sees_an_ardurover_and_drives_its_modes_and_parameters():
    """mavutil, pymavlink's own ground-station connection, as a script would use it."""
    from pymavlink import mavutil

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
        port = int(line.strip().rsplit(":", 1)[1])
        m = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=255)
        m.mav.heartbeat_send(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        assert m.wait_heartbeat(timeout=10) is not None
        mode_at_start = m.flightmode
        m.arducopter_arm()
        arm = m.recv_match(type="COMMAND_ACK", blocking=True, timeout=5)
        m.set_mode("MANUAL")
        mode_ack = m.recv_match(type="COMMAND_ACK", blocking=True, timeout=5)
        m.recv_match(type="HEARTBEAT", blocking=True, timeout=5)
        m.recv_match(type="HEARTBEAT", blocking=True, timeout=5)
        mode_after, armed = m.flightmode, m.motors_armed()
        m.param_fetch_all()
        deadline = time.monotonic() + 5
        while time.monotonic() < deadline and len(m.params) < 11:
            m.recv_match(type="PARAM_VALUE", blocking=True, timeout=1)
        params = dict(m.params)
        m.close()
        os.killpg(proc.pid, signal.SIGTERM)
        assert proc.wait(timeout=15) == 0
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert mode_at_start == "HOLD" and mode_after == "MANUAL" and armed
    assert arm.result == mode_ack.result == mav.MAV_RESULT_ACCEPTED
    assert params["SPEED_SCALE"] == 1.0 and params["LINK_TIMEOUT"] == 5.0 and len(params) == 11


def test_hold_stands_and_auto_resumes_at_the_cursor():
    from altar.geo import LocalFrame
    from altar.runtime.simulated import default_scenario

    sc = default_scenario()
    f = LocalFrame.at(*sc.origin)
    route = [(0.0, 0.0), (6.0, 0.0), (6.0, 6.0), (0.0, 6.0)]

    async def main():
        async with mavlink_robot(scenario=sc) as robot:
            rt = robot.runtime
            g = Gcs(mavlink_port(robot))
            g.heartbeat()
            await g.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
            await g.upload([(16, 6, *f.to_latlon(x, y)) for x, y in route])
            await g.command(mav.MAV_CMD_MISSION_START)
            loop = asyncio.get_running_loop()
            deadline = loop.time() + 30
            while loop.time() < deadline and rt.planner.route.cursor < 1:
                g.heartbeat()
                await asyncio.sleep(0.05)
            held = await g.set_mode(4)
            cursor_held = rt.planner.route.cursor
            deadline = loop.time() + 10
            while loop.time() < deadline and robot.world.true_speeds()[0] > 0.01:
                g.heartbeat()
                await asyncio.sleep(0.05)
            standing = robot.world.true_speeds()[0] <= 0.01
            hb = await g.wait_for("HEARTBEAT")
            resumed = await g.set_mode(10)
            cursor_resumed = rt.planner.route.cursor
            deadline = loop.time() + 30
            while loop.time() < deadline and rt.planner.route.cursor < 3:
                g.heartbeat()
                await asyncio.sleep(0.05)
            cursor_end = rt.planner.route.cursor
            g.close()
        return held, cursor_held, standing, hb, resumed, cursor_resumed, cursor_end

    held, cursor_held, standing, hb, resumed, cursor_resumed, cursor_end = asyncio.run(main())
    assert held == resumed == mav.MAV_RESULT_ACCEPTED
    assert cursor_held >= 1 and standing and hb.custom_mode == 4
    assert cursor_resumed == cursor_held  # AUTO takes up the route where it stood
    assert cursor_end == 3
