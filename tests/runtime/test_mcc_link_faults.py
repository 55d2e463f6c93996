"""The MCC link through a loopback TCP proxy that stalls or resets it, against the simulated
robot in auto: the link-loss failsafe holds (0x08), the robot waits for an MCC, and Set mode 1
from an MCC that is back resumes the route."""

from __future__ import annotations

import asyncio
from collections.abc import Callable

from mcc_proxy import MccLinkProxy

from altar.client import ConnectionLost, MccClient
from altar.protocol import Mode
from altar.runtime.simulated import SimulatedRobot, SimulatedRobotOptions
from altar.sim.scenario import parse_scenario

TIME_SCALE = 5.0
LINK_TIMEOUT_ROBOT_S = 5.0
STEP_WALL_S = 30.0


def _robot() -> SimulatedRobot:
    sc = parse_scenario(
        {"origin": {"lat": 57.0147, "lon": 9.986}, "waypoints": [[0.0, 0.0], [300.0, 0.0]]}
    )
    return SimulatedRobot(
        SimulatedRobotOptions(
            scenario=sc,
            time_scale=TIME_SCALE,
            listen_port=0,
            calibrated=True,
            preload_route=True,
            link_timeout_s=LINK_TIMEOUT_ROBOT_S / TIME_SCALE,  # wall seconds in the runtime
        )
    )


async def _until(cond: Callable[[], bool]) -> None:
    loop = asyncio.get_running_loop()
    deadline = loop.time() + STEP_WALL_S
    while not cond():
        assert loop.time() < deadline, "condition not met"
        await asyncio.sleep(0.005)


def _speed(robot: SimulatedRobot) -> float:
    return abs(robot.world.true_speeds()[0])


async def _drive_through(robot: SimulatedRobot, proxy: MccLinkProxy) -> MccClient:
    c = await MccClient.connect("127.0.0.1", proxy.port, keepalive_s=0.25 / TIME_SCALE)
    await c.set_mode(Mode.AUTO)
    await _until(lambda: _speed(robot) > 2.0)
    return c


def _run(body: Callable[[SimulatedRobot, MccLinkProxy, list[tuple[float, int]]], object]) -> None:
    async def main() -> None:
        robot = _robot()
        await robot.start()
        errors: list[tuple[float, int]] = []
        robot.runtime.topics.system_error.subscribe(lambda m: errors.append((m.t_s, int(m.code))))
        proxy = MccLinkProxy(robot.port)
        await proxy.start()
        try:
            await body(robot, proxy, errors)  # type: ignore[misc]
        finally:
            await proxy.close()
            await robot.stop()

    asyncio.run(main())


def test_a_stalled_link_holds_the_robot_and_the_mcc_resumes_it() -> None:
    async def body(robot: SimulatedRobot, proxy: MccLinkProxy, errors: list) -> None:  # type: ignore[type-arg]
        c = await _drive_through(robot, proxy)
        proxy.stall()
        # Lost after the link timeout (wall time in the runtime, so no robot-time bound here:
        # a loaded machine slows the robot's clock, not the wall).
        await _until(lambda: any(code == 0x08 for _, code in errors))
        await _until(lambda: _speed(robot) < 0.01)
        assert robot.runtime.controller.mode == Mode.MANUAL
        proxy.resume()  # what was held arrives now; the robot answers again
        assert await asyncio.wait_for(c.get_mode(), STEP_WALL_S) == Mode.MANUAL
        assert _speed(robot) < 0.01  # nothing resumed by itself
        await c.set_mode(Mode.AUTO)
        await _until(lambda: _speed(robot) > 0.5)
        await c.close()

    _run(body)


def test_a_reset_link_holds_the_robot_and_a_new_mcc_resumes_it() -> None:
    async def body(robot: SimulatedRobot, proxy: MccLinkProxy, errors: list) -> None:  # type: ignore[type-arg]
        c = await _drive_through(robot, proxy)
        proxy.reset()
        try:
            await asyncio.wait_for(c.get_mode(), STEP_WALL_S)
        except ConnectionLost:
            pass
        else:
            raise AssertionError("the reset link still answered")
        await c.close()
        await _until(lambda: any(code == 0x08 for _, code in errors))
        await _until(lambda: _speed(robot) < 0.01)
        c2 = await MccClient.connect("127.0.0.1", proxy.port, keepalive_s=0.25 / TIME_SCALE)
        assert await c2.get_mode() == Mode.MANUAL
        await c2.set_mode(Mode.AUTO)  # control was released: the new MCC takes it
        await _until(lambda: _speed(robot) > 0.5)
        await c2.close()

    _run(body)
