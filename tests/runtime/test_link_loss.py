"""Link-loss failsafe: the controlling MCC silent for link_timeout_s (wall) is lost."""

from __future__ import annotations

import asyncio

from altar.client import MccClient
from altar.geo import LocalFrame
from altar.runtime.inprocess import InProcessRobot
from altar.runtime.runtime import RuntimeConfig
from altar.sim.scenario import parse_scenario


def _scenario(length_m):
    return parse_scenario(
        {
            "origin": {"lat": 57.0147, "lon": 9.986},
            "waypoints": [[0, 0], [length_m, 0]],
            "controller": "helmsman",
        }
    )


async def _start(robot, sc, keepalive_s):
    errors: list[int] = []
    c = await MccClient.connect(
        "127.0.0.1", robot.port, keepalive_s=keepalive_s, on_system_error=errors.append
    )
    frame = LocalFrame.at(*sc.origin)
    for x, y in sc.waypoints:
        await c.add_waypoint(*frame.to_latlon(x, y))
    await c.set_mode(1)
    return c, errors


def test_hold_stops_and_releases_control_to_the_next_mcc():
    sc = _scenario(300)

    async def main():
        config = RuntimeConfig(link_timeout_s=0.5, link_loss="hold")
        async with InProcessRobot(sc, time_scale=10.0, config=config) as robot:
            lost, errors = await _start(robot, sc, keepalive_s=None)  # then silent
            await asyncio.sleep(0.3)
            assert robot.runtime.controller.mode == 1  # not yet
            await asyncio.sleep(0.5)
            assert errors == [0x08]
            assert robot.runtime.controller.mode == 2
            assert robot.runtime.controller.chain.stop_detail == "MCC link lost"
            other = await MccClient.connect("127.0.0.1", robot.port)
            await other.set_mode(1)  # control was released: accepted
            await other.close()
            await lost.close()

    asyncio.run(main())


def test_keep_alive_keeps_the_link():
    sc = _scenario(300)

    async def main():
        config = RuntimeConfig(link_timeout_s=0.5)
        async with InProcessRobot(sc, time_scale=10.0, config=config) as robot:
            c, errors = await _start(robot, sc, keepalive_s=0.1)
            await asyncio.sleep(1.5)
            assert errors == [] and robot.runtime.controller.mode == 1
            await c.close()

    asyncio.run(main())


def test_continue_finishes_the_route_then_stops():
    sc = _scenario(12)

    async def main():
        config = RuntimeConfig(link_timeout_s=0.3, link_loss="continue")
        async with InProcessRobot(sc, time_scale=10.0, config=config) as robot:
            c, errors = await _start(robot, sc, keepalive_s=None)
            await asyncio.sleep(0.6)
            assert errors == [] and robot.runtime.controller.mode == 1  # still driving
            for _ in range(400):
                if errors:
                    break
                await asyncio.sleep(0.01)
            assert errors == [0x08]
            st = robot.world.state
            assert abs(st.x_m - 12.0) < 0.1  # it finished the route first
            await c.close()

    asyncio.run(main())


def test_a_controlling_mcc_that_disconnects_in_auto_is_lost_too():
    sc = _scenario(300)

    async def main():
        config = RuntimeConfig(link_timeout_s=0.5, link_loss="hold")
        async with InProcessRobot(sc, time_scale=10.0, config=config) as robot:
            c, _ = await _start(robot, sc, keepalive_s=None)
            await c.close()  # the MCC crashed
            await asyncio.sleep(1.0)
            assert robot.runtime.controller.mode == 2
            assert robot.runtime.controller.chain.stop_detail == "MCC link lost"

    asyncio.run(main())


def test_a_silent_mcc_in_manual_only_loses_control():
    sc = _scenario(300)

    async def main():
        config = RuntimeConfig(link_timeout_s=0.3)
        async with InProcessRobot(sc, time_scale=10.0, config=config) as robot:
            c = await MccClient.connect("127.0.0.1", robot.port, keepalive_s=None)
            await c.set_mode(2)  # takes control
            await asyncio.sleep(0.6)
            assert robot.runtime.controller.chain.safety_stop is None  # the dead-man suffices
            other = await MccClient.connect("127.0.0.1", robot.port)
            await other.set_mode(2)  # control was released to it
            await other.close()
            await c.close()

    asyncio.run(main())


def test_after_the_controller_left_another_live_mcc_keeps_mission_control_present():
    sc = _scenario(300)

    async def main():
        config = RuntimeConfig(link_timeout_s=0.5, link_loss="hold")
        async with InProcessRobot(sc, time_scale=10.0, config=config) as robot:
            watcher = await MccClient.connect("127.0.0.1", robot.port, keepalive_s=0.1)
            c, _ = await _start(robot, sc, keepalive_s=None)
            await c.close()  # the one-shot command exits; the watcher stays
            await asyncio.sleep(1.0)
            assert robot.runtime.controller.mode == 1
            await watcher.close()
            await asyncio.sleep(1.0)
            assert robot.runtime.controller.mode == 2  # now nobody is there

    asyncio.run(main())
