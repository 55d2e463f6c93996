"""The onboard runtime end to end over loopback TCP, on an in-process world at high time scale."""

from __future__ import annotations

import asyncio
import math
import time
from pathlib import Path

import pytest

from altar.client import CommandRefused, MccClient
from altar.geo import LocalFrame
from altar.protocol import GuidanceFlag, GuidanceStatus, PoseStatus, SensorId
from altar.runtime.inprocess import InProcessRobot
from altar.sim.scenario import load_scenario, parse_scenario

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"
SCALE = 20.0


def _line_scenario(**sensors):
    data = {
        "name": "line",
        "origin": {"lat": 57.0147, "lon": 9.986},
        "waypoints": [[0, 0], [300, 0], [300, 10]],
        "controller": "helmsman",
    }
    if sensors:
        data["sensors"] = sensors
    return parse_scenario(data)


async def _latest(client, kind, pred=lambda s: True, timeout=10.0):
    async def first():
        async for item in client.statuses():
            if isinstance(item.status, kind) and pred(item.status):
                return item.status
        return None

    return await asyncio.wait_for(first(), timeout)


async def _route(client, frame, points):
    for x, y in points:
        await client.add_waypoint(*frame.to_latlon(x, y))


async def _until(robot, t_robot):
    while robot.clock.now() < t_robot:
        await asyncio.sleep(0.005)


def run(coro):
    return asyncio.run(asyncio.wait_for(coro, 60))


def test_route_through_the_protocol_matches_altar_sim():
    from altar.sim.metrics import score
    from altar.sim.run import simulate

    sc = load_scenario(SCENARIOS / "seed-route-half.toml")

    async def main():
        async with InProcessRobot(sc, time_scale=SCALE, controller="helmsman") as robot:
            c = await MccClient.connect("127.0.0.1", robot.port)
            frame = LocalFrame.at(*sc.origin)
            await _route(c, frame, sc.waypoints)
            await c.subscribe(SensorId.GUIDANCE, hz=10)
            await c.set_mode(1)
            await _latest(c, GuidanceStatus, lambda g: g.flags & GuidanceFlag.ROUTE_ACTIVE)
            await _latest(
                c,
                GuidanceStatus,
                lambda g: not g.flags & GuidanceFlag.ROUTE_ACTIVE,
                timeout=120 / SCALE + 10,
            )
            st = robot.world.state
            await c.close()
            return st, robot.clock.now()

    st, t_end = run(main())
    ref = simulate(sc, "helmsman")
    end = sc.waypoints[-1]
    assert math.hypot(st.x_m - end[0], st.y_m - end[1]) <= 0.055  # r.2 through the protocol
    m = score(ref.trajectory, sc.waypoints, sc.duration_limit_s).metrics
    assert t_end == pytest.approx(m["route_time_s"], abs=3.0)


def test_modes_refusals_control_rule_and_abort_resume():
    sc = _line_scenario()

    async def main():
        async with InProcessRobot(sc, time_scale=SCALE, calibrated=False) as robot:
            a = await MccClient.connect("127.0.0.1", robot.port)
            b = await MccClient.connect("127.0.0.1", robot.port)
            frame = LocalFrame.at(*sc.origin)
            await _route(a, frame, sc.waypoints)  # a takes control
            with pytest.raises(CommandRefused) as e:
                await a.set_mode(1)  # uncalibrated
            assert e.value.code == 0x05
            with pytest.raises(CommandRefused) as e:
                await b.set_mode(2)  # a holds control
            assert e.value.code == 0x05
            from altar.estimation.calibration import CompassCalibration

            robot.runtime.controller.calibration = CompassCalibration()
            await a.set_mode(1)
            await _until(robot, robot.clock.now() + 3.0)
            moving = robot.world.true_speeds()[0]
            assert moving > 0.5
            await b.abort()  # abort from anyone
            assert await a.get_mode() == 2
            await _until(robot, robot.clock.now() + 2.0)
            assert abs(robot.world.true_speeds()[0]) < 0.01
            cursor = robot.runtime.planner.route.cursor
            await a.set_mode(1)  # resumes at the cursor's segment
            await _until(robot, robot.clock.now() + 2.0)
            assert robot.runtime.planner.route.cursor == cursor
            assert robot.world.true_speeds()[0] > 0.3
            await a.close()
            await b.close()

    run(main())


def test_clear_during_a_run_stops_the_vehicle():
    sc = _line_scenario()

    async def main():
        async with InProcessRobot(sc, time_scale=SCALE) as robot:
            c = await MccClient.connect("127.0.0.1", robot.port)
            await _route(c, LocalFrame.at(*sc.origin), sc.waypoints)
            await c.set_mode(1)
            await _until(robot, robot.clock.now() + 3.0)
            assert robot.world.true_speeds()[0] > 0.5
            await c.clear_waypoints()
            assert await c.get_mode() == 2
            assert (await c.get_waypoints()).points == ()
            await _until(robot, robot.clock.now() + 2.0)
            assert abs(robot.world.true_speeds()[0]) < 0.01
            await c.close()

    run(main())


def test_drive_in_auto_switches_to_manual_and_the_dead_man_stops():
    sc = _line_scenario()

    async def main():
        async with InProcessRobot(sc, time_scale=5.0) as robot:
            c = await MccClient.connect("127.0.0.1", robot.port)
            await c.set_mode(1)
            await c.drive(1.0, 0.0)
            assert await c.get_mode() == 2
            for _ in range(10):
                await c.drive(1.0, 0.0)
                await asyncio.sleep(0.05)
            assert robot.world.true_speeds()[0] > 0.5
            t_wall = time.monotonic()
            while robot.world.true_speeds()[0] > 0.01 and time.monotonic() - t_wall < 3:
                await asyncio.sleep(0.02)
            # Stopped by the dead-man: 0.5 s WALL after the last command, then braking.
            assert time.monotonic() - t_wall == pytest.approx(0.5 + 0.2, abs=0.35)
            await c.close()

    run(main())


def test_failsafe_through_the_server_sends_cause_then_0x08():
    sc = _line_scenario(gps_outages=[[3.0, 30.0]])

    async def main():
        async with InProcessRobot(sc, time_scale=SCALE) as robot:
            errors: list[int] = []
            c = await MccClient.connect("127.0.0.1", robot.port, on_system_error=errors.append)
            await _route(c, LocalFrame.at(*sc.origin), sc.waypoints)
            await c.set_mode(1)
            while len(errors) < 2 and robot.clock.now() < 20:
                await asyncio.sleep(0.02)
            assert errors[:2] == [0x03, 0x08]
            assert await c.get_mode() == 2
            with pytest.raises(CommandRefused) as e:
                await c.drive(0.5, 0.0)  # motion refused until Set mode clears the stop
            assert e.value.code == 0x05
            await c.close()

    run(main())


def test_a_second_client_sees_the_same_statuses():
    sc = _line_scenario()

    async def main():
        async with InProcessRobot(sc, time_scale=SCALE) as robot:
            a = await MccClient.connect("127.0.0.1", robot.port)
            b = await MccClient.connect("127.0.0.1", robot.port)
            for c in (a, b):
                await c.subscribe(SensorId.POSE, hz=5)
            pa = await _latest(a, PoseStatus)
            pb = await _latest(b, PoseStatus)
            assert pa.lat_deg == pytest.approx(pb.lat_deg, abs=1e-7)
            assert pa.position_mode == pb.position_mode == 3
            await a.close()
            await b.close()

    run(main())


def test_auto_refused_without_rtk_fixed():
    sc = _line_scenario(rtk_float=[[0.0, 100.0]])

    async def main():
        async with InProcessRobot(sc, time_scale=SCALE) as robot:
            c = await MccClient.connect("127.0.0.1", robot.port)
            await _route(c, LocalFrame.at(*sc.origin), sc.waypoints)
            with pytest.raises(CommandRefused) as e:
                await c.set_mode(1)
            assert e.value.code == 0x05
            assert robot.runtime.controller.mode == 2
            await c.close()

    run(main())
