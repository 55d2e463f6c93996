"""Battery, bumper and gamepad failsafes of the Controller node (issue 9), over the protocol."""

from __future__ import annotations

import asyncio

from altar.client import MccClient
from altar.geo import LocalFrame
from altar.protocol import GuidanceStatus, SensorId
from altar.runtime.controller_node import ControllerConfig
from altar.runtime.inprocess import InProcessRobot
from altar.runtime.runtime import RuntimeConfig
from altar.runtime.topics import Roc4IoCard
from altar.sim.scenario import parse_scenario

SC = parse_scenario(
    {
        "origin": {"lat": 57.0147, "lon": 9.986},
        "waypoints": [[0, 0], [300, 0]],
        "controller": "helmsman",
    }
)


async def _started(robot, errors):
    c = await MccClient.connect("127.0.0.1", robot.port, on_system_error=errors.append)
    frame = LocalFrame.at(*SC.origin)
    for x, y in SC.waypoints:
        await c.add_waypoint(*frame.to_latlon(x, y))
    await c.set_mode(1)
    t_end = robot.clock.now() + 3.0
    while robot.clock.now() < t_end:
        await asyncio.sleep(0.005)
    assert robot.world.true_speeds()[0] > 1.0
    return c


async def _wait(pred, timeout=5.0):
    deadline = asyncio.get_running_loop().time() + timeout
    while not pred():
        assert asyncio.get_running_loop().time() < deadline
        await asyncio.sleep(0.005)


def test_bumper_stops_at_once_and_sends_0x08():
    async def main():
        async with InProcessRobot(SC, time_scale=20.0) as robot:
            errors: list[int] = []
            c = await _started(robot, errors)
            commands = []
            robot.runtime.topics.set_velocity.subscribe(commands.append)
            t = robot.clock.now()
            robot.runtime.topics.iocard.publish(Roc4IoCard(t, True, False, False), t)
            # The zero command goes out in the same call, not at the next control cycle.
            assert commands and commands[0].v_mps == 0.0 and commands[0].t_s == t
            await _wait(lambda: 0x08 in errors)
            assert robot.runtime.controller.mode == 2
            assert robot.runtime.controller.chain.stop_detail == "front bumper"
            await c.close()

    asyncio.run(main())


def test_battery_low_reports_0x01_and_holds_when_configured():
    async def main(hold):
        config = RuntimeConfig(control=ControllerConfig(battery_low_pct=20, battery_low_hold=hold))
        async with InProcessRobot(SC, time_scale=20.0, config=config) as robot:
            errors: list[int] = []
            c = await _started(robot, errors)
            robot.bridge.battery_pct = 15
            await _wait(lambda: 0x01 in errors)
            if hold:
                await _wait(lambda: 0x08 in errors)
                assert robot.runtime.controller.mode == 2
            else:
                await asyncio.sleep(0.1)
                assert 0x08 not in errors and robot.runtime.controller.mode == 1
            await c.close()

    asyncio.run(main(False))
    asyncio.run(main(True))


def test_gamepad_override_is_reported_in_guidance():
    async def main():
        async with InProcessRobot(SC, time_scale=20.0) as robot:
            c = await MccClient.connect("127.0.0.1", robot.port)
            await c.subscribe(SensorId.GUIDANCE, hz=20)
            t = robot.clock.now()
            robot.runtime.topics.iocard.publish(Roc4IoCard(t, False, False, True), t)

            async def flagged():
                async for item in c.statuses():
                    s = item.status
                    if isinstance(s, GuidanceStatus) and s.flags & 0x20:
                        return s

            await asyncio.wait_for(flagged(), 5)
            await c.close()

    asyncio.run(main())


def test_auto_with_a_bumper_still_pressed_is_stopped_again():
    async def main():
        async with InProcessRobot(SC, time_scale=20.0) as robot:
            errors: list[int] = []
            c = await _started(robot, errors)
            t = robot.clock.now()
            robot.runtime.topics.iocard.publish(Roc4IoCard(t, True, False, False), t)
            await _wait(lambda: robot.runtime.controller.mode == 2)
            await c.set_mode(1)  # still pressed
            await _wait(lambda: errors.count(0x08) >= 2)
            assert robot.runtime.controller.mode == 2
            await c.close()

    asyncio.run(main())


def test_the_robots_geofence_and_cross_track_abort_are_wired_from_its_configuration():
    from altar.geo import LocalFrame
    from altar.runtime.planner_node import PlannerConfig

    frame = LocalFrame.at(*SC.origin)
    fence = tuple(frame.to_latlon(x, y) for x, y in [(-5, -5), (5, -5), (5, 5), (-5, 5)])
    config = RuntimeConfig(planner=PlannerConfig(origin=SC.origin, geofence=fence))

    async def main():
        async with InProcessRobot(SC, time_scale=10.0, config=config) as robot:
            fs = robot.runtime.controller.chain.params.failsafe
            assert fs.max_xte_abort_m == 1.0  # the robot guards the line by default
            assert len(fs.geofence_local) == 4
            errors: list[int] = []
            c = await MccClient.connect("127.0.0.1", robot.port, on_system_error=errors.append)
            while not errors and robot.clock.now() < 20:
                await c.drive(1.5, 0.0)  # straight out of the 5 m fence, by hand
                await asyncio.sleep(0.02)
            assert errors == [0x08]
            assert robot.runtime.controller.chain.stop_detail == "left the geofence"
            assert 5.0 < robot.world.state.x_m < 5.0 + 1.5 * 0.05 + 1.5**2 / (2 * 2.73) + 0.1
            await c.close()

    asyncio.run(main())
