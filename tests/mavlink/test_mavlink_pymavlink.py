"""pymavlink as the ground station, for what MAVSDK does not exercise: identity and versions,
the control rule and Abort, refused modes and mission items, parameters, STATUSTEXT, streams,
MANUAL_CONTROL, ground-station link loss."""

from __future__ import annotations

import asyncio

import pytest
from pymavlink.dialects.v20 import common as mav

from altar.control.failsafe import StopReason
from altar.geo import LocalFrame
from altar.mavlink.protocol_version import MSG_ID as PROTOCOL_VERSION
from altar.protocol import Mode
from altar.runtime.simulated import default_scenario

SC = default_scenario()
FRAME = LocalFrame.at(*SC.origin)
WP = mav.MAV_CMD_NAV_WAYPOINT
GLOBAL = mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT


def _item(x: float, y: float, cmd: int = WP, frame: int = GLOBAL):
    lat, lon = FRAME.to_latlon(x, y)
    return (cmd, frame, lat, lon)


def run(coro):
    return asyncio.run(asyncio.wait_for(coro, 120))


def test_identity_versions_and_default_streams(robot_with_mavlink, port_of, gcs_class):
    async def main():
        async with robot_with_mavlink() as robot:
            g = gcs_class(port_of(robot))
            g.heartbeat()
            hb = await g.wait_for("HEARTBEAT")
            r1 = await g.command(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
            av = await g.wait_for("AUTOPILOT_VERSION")
            r2 = await g.command(mav.MAV_CMD_REQUEST_MESSAGE, PROTOCOL_VERSION)
            pv = await g.wait_for("PROTOCOL_VERSION")
            r3 = await g.command(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_HOME_POSITION)
            home = await g.wait_for("HOME_POSITION")
            kinds = set()
            for kind in ("SYS_STATUS", "GLOBAL_POSITION_INT", "GPS_RAW_INT", "ATTITUDE",
                         "BATTERY_STATUS"):  # fmt: skip
                kinds.add((await g.wait_for(kind)).get_type())
            sys_status = await g.wait_for("SYS_STATUS")
            gps = await g.wait_for("GPS_RAW_INT")
            g.close()
        return hb, r1, av, r2, pv, r3, home, kinds, sys_status, gps

    hb, r1, av, r2, pv, r3, home, kinds, sys_status, gps = run(main())
    assert (hb.type, hb.autopilot) == (mav.MAV_TYPE_GROUND_ROVER, mav.MAV_AUTOPILOT_ARDUPILOTMEGA)
    assert hb.custom_mode == 4 and not hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED
    assert r1 == r2 == r3 == mav.MAV_RESULT_ACCEPTED
    caps = av.capabilities
    for cap in ("MISSION_INT", "COMMAND_INT", "MAVLINK2", "PARAM_FLOAT"):
        assert caps & getattr(mav, f"MAV_PROTOCOL_CAPABILITY_{cap}")
    assert (pv.version, pv.min_version, pv.max_version) == (200, 100, 200)
    assert abs(home.latitude * 1e-7 - SC.origin[0]) < 1e-6
    assert len(kinds) == 5
    # calibrated, RTK fixed, pose, motors, battery: healthy and pre-arm passed
    assert sys_status.onboard_control_sensors_health & mav.MAV_SYS_STATUS_PREARM_CHECK
    assert gps.fix_type == mav.GPS_FIX_TYPE_RTK_FIXED and gps.satellites_visible > 0


def test_control_rule_refusals_and_abort_from_any_ground_station(
    robot_with_mavlink, port_of, gcs_class
):
    async def main():
        async with robot_with_mavlink() as robot:
            a = gcs_class(port_of(robot), sysid=250)
            b = gcs_class(port_of(robot), sysid=251)
            a.heartbeat()
            b.heartbeat()
            res = {}
            res["rtl"] = await a.set_mode(11)  # RTL: not a mode of this robot
            res["auto_disarmed"] = await a.set_mode(10)
            res["start_disarmed"] = await a.command(mav.MAV_CMD_MISSION_START)
            res["arm_a"] = await a.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
            res["mode_b"] = await b.set_mode(0)
            res["arm_b"] = await b.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
            res["upload_b"] = await b.upload([_item(0, 0), _item(10, 0)])
            armed_hb = await a.wait_for(
                "HEARTBEAT", lambda m: m.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED
            )
            res["upload_a"] = await a.upload([_item(0, 0), _item(10, 0)])
            res["auto_a"] = await a.set_mode(10)
            mode_auto = robot.runtime.controller.mode
            res["force_b"] = await b.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, 21196)
            mode_after = robot.runtime.controller.mode
            armed_after = robot.runtime.session.armed
            res["term_b"] = await b.command(mav.MAV_CMD_DO_FLIGHTTERMINATION, 1)
            res["change_speed"] = await a.command(mav.MAV_CMD_DO_CHANGE_SPEED, 1, 1.0)
            res["takeoff"] = await a.command(mav.MAV_CMD_NAV_TAKEOFF)
            a.close()
            b.close()
        return res, armed_hb, mode_auto, mode_after, armed_after

    res, armed_hb, mode_auto, mode_after, armed_after = run(main())
    assert res["rtl"] == mav.MAV_RESULT_UNSUPPORTED
    assert res["auto_disarmed"] == res["start_disarmed"] == mav.MAV_RESULT_TEMPORARILY_REJECTED
    assert res["arm_a"] == mav.MAV_RESULT_ACCEPTED
    assert res["mode_b"] == res["arm_b"] == mav.MAV_RESULT_DENIED
    assert res["upload_b"] == mav.MAV_MISSION_DENIED
    assert armed_hb.custom_mode == 4
    assert res["upload_a"] == mav.MAV_MISSION_ACCEPTED
    assert res["auto_a"] == mav.MAV_RESULT_ACCEPTED and mode_auto == int(Mode.AUTO)
    # a forced disarm is Abort, accepted from the station that does not hold control
    assert res["force_b"] == mav.MAV_RESULT_ACCEPTED
    assert mode_after == int(Mode.MANUAL) and armed_after is False
    assert res["term_b"] == mav.MAV_RESULT_ACCEPTED
    assert res["change_speed"] == res["takeoff"] == mav.MAV_RESULT_UNSUPPORTED


def test_mission_items_refused_explicitly_the_old_route_stays_and_download_shows_the_merge(
    robot_with_mavlink, port_of, gcs_class
):
    async def main():
        async with robot_with_mavlink() as robot:
            g = gcs_class(port_of(robot))
            g.heartbeat()
            res = {}
            res["ok"] = await g.upload([_item(0, 0), _item(10, 0), _item(10.05, 0), _item(10, 5)])
            merged = await g.download()
            res["speed"] = await g.upload(
                [_item(0, 0), (mav.MAV_CMD_DO_CHANGE_SPEED, 0, 0.0, 0.0), _item(5, 5)]
            )
            speed_text = await g.wait_for("STATUSTEXT")
            res["land"] = await g.upload([_item(0, 0), _item(5, 5, cmd=mav.MAV_CMD_NAV_LAND)])
            res["local"] = await g.upload([_item(0, 0), _item(5, 5, frame=mav.MAV_FRAME_LOCAL_NED)])
            res["far"] = await g.upload([_item(0, 0), _item(5000, 0)])
            first = await g.wait_for("STATUSTEXT", lambda m: "item 2" in m.text)
            chunks = [first.text]
            while True:  # the rest of the chunked text (same id)
                m = await g.wait_for("STATUSTEXT", lambda m, i=first.id: m.id == i)
                chunks.append(m.text)
                if len(m.text) < 50:
                    break
            far_text = "".join(chunks)
            after = await g.download()
            g.close()
        return res, merged, speed_text, far_text, after

    res, merged, speed_text, far_text, after = run(main())
    assert res["ok"] == mav.MAV_MISSION_ACCEPTED
    assert len(merged) == 1 + 3  # home + the route after its 0.1 m merge
    assert res["speed"] == res["land"] == mav.MAV_MISSION_UNSUPPORTED
    assert "DO_CHANGE_SPEED" in speed_text.text
    assert res["local"] == mav.MAV_MISSION_UNSUPPORTED_FRAME
    assert res["far"] == mav.MAV_MISSION_INVALID_PARAM5_X
    assert "from the mission origin (max 2000 m)" in far_text
    assert after == merged  # nothing half-applied


def test_parameters_validated_and_applied_read_only_refused(robot_with_mavlink, port_of, gcs_class):
    async def main():
        async with robot_with_mavlink() as robot:
            g = gcs_class(port_of(robot))
            g.heartbeat()
            g.send(mav.MAVLink_param_request_list_message(1, 1))
            first = await g.wait_for("PARAM_VALUE")
            names = {first.param_id}
            for _ in range(first.param_count - 1):
                names.add((await g.wait_for("PARAM_VALUE")).param_id)
            g.send(mav.MAVLink_param_set_message(1, 1, b"SPEED_SCALE", 0.5, 9))
            ok = await g.wait_for("PARAM_VALUE", lambda m: m.param_id == "SPEED_SCALE")
            applied = robot.runtime.controller.chain.speed_scale
            g.send(mav.MAVLink_param_set_message(1, 1, b"SPEED_SCALE", 2.0, 9))
            bad = await g.wait_for("PARAM_VALUE", lambda m: m.param_id == "SPEED_SCALE")
            bad_text = await g.wait_for("STATUSTEXT")
            g.send(mav.MAVLink_param_set_message(1, 1, b"FS_RTK_REQUIRE", 0.0, 9))
            ro = await g.wait_for("PARAM_VALUE", lambda m: m.param_id == "FS_RTK_REQUIRE")
            ro_text = await g.wait_for("STATUSTEXT")
            g.send(mav.MAVLink_param_set_message(1, 1, b"LOS_MIN_M", 1.2, 9))
            law = await g.wait_for("PARAM_VALUE", lambda m: m.param_id == "LOS_MIN_M")
            law_applied = robot.runtime.controller.chain.controller.params.lookahead_min_m
            g.send(mav.MAVLink_param_request_read_message(1, 1, b"LINK_TIMEOUT", -1))
            lt = await g.wait_for("PARAM_VALUE", lambda m: m.param_id == "LINK_TIMEOUT")
            g.close()
        return names, ok, applied, bad, bad_text, ro, ro_text, law, law_applied, lt

    names, ok, applied, bad, bad_text, ro, ro_text, law, law_applied, lt = run(main())
    assert {"SPEED_SCALE", "LINK_TIMEOUT", "FS_XTE_ABORT", "FS_RTK_REQUIRE", "LOS_MIN_M"} <= names
    assert all(len(n) <= 16 for n in names)
    assert ok.param_value == pytest.approx(0.5) and applied == pytest.approx(0.5)
    assert bad.param_value == pytest.approx(0.5) and "outside" in bad_text.text
    assert ro.param_value == 1.0 and "read-only" in ro_text.text
    assert law.param_value == pytest.approx(1.2) and law_applied == pytest.approx(1.2)
    assert lt.param_value == pytest.approx(5.0)


def test_statustext_carries_system_errors_by_name(robot_with_mavlink, port_of, gcs_class):
    async def main():
        async with robot_with_mavlink() as robot:
            g = gcs_class(port_of(robot))
            g.heartbeat()
            await g.wait_for("HEARTBEAT")
            robot.runtime.controller.raise_alert(StopReason.BATTERY_LOW)
            robot.runtime.controller._trip(StopReason.SAFETY_STOP, "test")
            t1 = await g.wait_for("STATUSTEXT", lambda m: "0x01" in m.text)
            t2 = await g.wait_for("STATUSTEXT", lambda m: "0x08" in m.text)
            hb = await g.wait_for("HEARTBEAT", lambda m: m.system_status == mav.MAV_STATE_CRITICAL)
            g.close()
        return t1, t2, hb

    t1, t2, hb = run(main())
    assert t1.text == "ALTAR 0x01 BATTERY_LOW" and t1.severity == mav.MAV_SEVERITY_WARNING
    assert t2.text == "ALTAR 0x08 SAFETY_STOP" and t2.severity == mav.MAV_SEVERITY_CRITICAL
    assert hb.custom_mode == 4


def test_message_interval_and_manual_control_under_arming(robot_with_mavlink, port_of, gcs_class):
    async def main():
        async with robot_with_mavlink() as robot:
            g = gcs_class(port_of(robot))
            g.heartbeat()
            off = await g.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_ATTITUDE, -1)
            on = await g.command(
                mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, 200_000
            )
            await g.wait_for("HEARTBEAT")
            mark = len(g.seen)
            await g.wait_for("HEARTBEAT")  # 1 robot second: ATTITUDE would have come 5 times
            attitudes = sum(1 for m in g.seen[mark:] if m.get_type() == "ATTITUDE")
            ext = sum(1 for m in g.seen[mark:] if m.get_type() == "EXTENDED_SYS_STATE")
            bad = await g.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, 9999, 1000)
            c = robot.runtime.controller
            g.send(mav.MAVLink_manual_control_message(1, 600, 0, 0, 0, 0))
            await asyncio.sleep(0.2)
            ignored = robot.runtime.mavlink.vehicle.manual_ignored
            await g.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
            manual = await g.set_mode(0)
            loop = asyncio.get_running_loop()
            moving = False
            deadline = loop.time() + 10
            while loop.time() < deadline and not moving:
                g.send(mav.MAVLink_manual_control_message(1, 600, 0, 0, 0, 0))
                g.heartbeat()
                await asyncio.sleep(0.05)
                moving = robot.world.true_speeds()[0] > 0.3
            # the dead-man (0.5 wall s): no more MANUAL_CONTROL stops the vehicle
            deadline = loop.time() + 10
            while loop.time() < deadline and robot.world.true_speeds()[0] > 0.01:
                await asyncio.sleep(0.05)
            stopped = robot.world.true_speeds()[0] <= 0.01
            g.close()
        return off, on, attitudes, ext, bad, ignored, manual, moving, stopped, c.mode

    off, on, attitudes, ext, bad, ignored, manual, moving, stopped, mode = run(main())
    assert off == on == mav.MAV_RESULT_ACCEPTED and bad == mav.MAV_RESULT_UNSUPPORTED
    assert attitudes <= 1 and ext >= 4
    assert ignored == 1  # disarmed: MANUAL_CONTROL does nothing
    assert manual == mav.MAV_RESULT_ACCEPTED and moving and stopped and mode == int(Mode.MANUAL)


def test_a_controlling_ground_station_without_heartbeats_is_lost_and_auto_holds(
    robot_with_mavlink, port_of, gcs_class
):
    async def main():
        async with robot_with_mavlink(link_timeout_s=1.0) as robot:
            g = gcs_class(port_of(robot))
            other = gcs_class(port_of(robot), sysid=200)
            g.heartbeat()
            await g.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
            await g.upload([_item(0, 0), _item(40, 0)])
            await g.command(mav.MAV_CMD_MISSION_START)
            auto = robot.runtime.controller.mode
            denied = await other.set_mode(4)
            # g goes silent (no heartbeat): after 1 wall second, link loss holds the robot
            loop = asyncio.get_running_loop()
            deadline = loop.time() + 10
            while loop.time() < deadline and robot.runtime.controller.mode == int(Mode.AUTO):
                await asyncio.sleep(0.05)
            held = robot.runtime.controller.mode
            stop_text = await other.wait_for("STATUSTEXT", lambda m: "0x08" in m.text)
            other.heartbeat()
            took = await other.set_mode(4)
            g.close()
            other.close()
        return auto, denied, held, stop_text, took

    auto, denied, held, stop_text, took = run(main())
    assert auto == int(Mode.AUTO) and denied == mav.MAV_RESULT_DENIED
    assert held == int(Mode.MANUAL) and "SAFETY_STOP" in stop_text.text
    assert took == mav.MAV_RESULT_ACCEPTED  # control was released
