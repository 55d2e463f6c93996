"""The dashboard's MCC link over 127.0.0.1, against the in-memory robot: commands, refusals,
route sync and reconnecting with backoff after the robot goes away."""

from __future__ import annotations

import asyncio
import math
import time
from collections.abc import Awaitable, Callable
from typing import Any

import pytest

from altar.client import MccClient
from altar.dashboard.link import Backoff, RobotLink
from altar.dashboard.telemetry import Telemetry
from altar.fake_robot import FakeRobot, FakeRobotParams
from altar.geo import LocalFrame
from altar.protocol import Mode
from altar.server import MccServer

LAT0, LON0 = 57.0147, 9.9860
FRAME = LocalFrame.at(LAT0, LON0)
FAST = Backoff(initial_s=0.05, factor=2.0, max_s=0.2)


async def until(cond: Callable[[], bool], timeout_s: float = 5.0, what: str = "") -> None:
    deadline = time.monotonic() + timeout_s
    while not cond():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what or cond}")
        await asyncio.sleep(0.02)


def run(
    test: Callable[[MccServer, FakeRobot, RobotLink, list[dict[str, Any]]], Awaitable[None]],
) -> None:
    async def main() -> None:
        robot = FakeRobot(FakeRobotParams(start_lat_deg=LAT0, start_lon_deg=LON0))
        server = MccServer(robot, "127.0.0.1", 0)
        await server.start()
        events: list[dict[str, Any]] = []
        link = RobotLink(
            "127.0.0.1", server.port, Telemetry(), events.append, backoff=FAST, route_poll_s=0.2
        )
        task = asyncio.create_task(link.run())
        try:
            await until(lambda: link.state == "connected", what="the link to connect")
            await asyncio.wait_for(test(server, robot, link, events), 20.0)
        finally:
            task.cancel()
            with pytest.raises(asyncio.CancelledError):
                await task
            await server.close()

    asyncio.run(main())


def test_commands_reach_the_robot_in_map_metres() -> None:
    async def test(server: MccServer, robot: FakeRobot, link: RobotLink, events: list[Any]) -> None:
        t = link.telemetry
        await until(lambda: t.pose is not None and t.guidance is not None, what="statuses")
        # No route and no origin: the first pose fixed the map, so the vehicle stands at (0, 0).
        assert t.live_message(time.time())["pose"]["x"] == pytest.approx(0.0, abs=1e-6)
        assert any(e["type"] == "frame" for e in events)
        for x, y in [(0.0, 3.0), (2.0, 8.0)]:
            reply = await link.command("add_waypoint", {"x": x, "y": y})
            assert reply["ok"] is True, reply
        wps = robot.waypoints()
        assert len(wps) == 2
        assert wps[1] == pytest.approx(FRAME.to_latlon(2.0, 8.0), abs=1e-9)
        # The route came back from the robot at once, in map metres.
        assert [p["y"] for p in t.route_message()["points"]] == pytest.approx([3.0, 8.0], abs=1e-3)
        assert (await link.command("add_waypoint_here", {}))["ok"]
        assert len(robot.waypoints()) == 3
        assert (await link.command("set_mode", {"mode": "auto"}))["ok"]
        assert robot.mode() == Mode.AUTO
        await until(lambda: robot.state.y_m > 0.3, what="the vehicle to move in auto")
        await until(lambda: t.guidance is not None and t.guidance.mode == 1, what="guidance")
        assert (await link.command("abort", {}))["ok"]
        assert robot.mode() == Mode.MANUAL
        assert (await link.command("clear_waypoints", {}))["ok"]
        assert robot.waypoints() == () and t.route == ()
        assert (await link.command("drive", {"v": 0.5, "w": 0.0}))["ok"]

    run(test)


def test_bad_arguments_are_answered_not_sent() -> None:
    async def test(server: MccServer, robot: FakeRobot, link: RobotLink, events: list[Any]) -> None:
        for name, args, text in [
            ("drive", {"v": math.nan, "w": 0.0}, "not finite"),
            ("drive", {"v": "fast", "w": 0.0}, "not a number"),
            ("set_mode", {"mode": "warp"}, "not auto, manual or calibrate"),
            ("launch", {}, "unknown command"),
        ]:
            reply = await link.command(name, args)
            assert reply["ok"] is False and text in reply["text"], reply
            assert "code" not in reply
        assert robot.mode() == Mode.MANUAL and robot.waypoints() == ()

    run(test)


def test_refusals_carry_the_code_and_say_why() -> None:
    async def test(server: MccServer, robot: FakeRobot, link: RobotLink, events: list[Any]) -> None:
        async with await MccClient.connect("127.0.0.1", server.port) as other:
            await other.clear_waypoints()  # the other MCC takes control
            await until(lambda: link.telemetry.guidance is not None, what="guidance")
            reply = await link.command("add_waypoint", {"x": 1.0, "y": 1.0})
            assert reply["ok"] is False and reply["code"] == 0x05
            assert reply["meaning"] == "refused now"
            assert "another MCC may hold control" in reply["text"]
            # Abort is accepted from every client, always.
            assert (await link.command("abort", {}))["ok"]
        # Its control ends with its connection.
        await until(lambda: robot.waypoints() == (), what="nothing")
        reply = await link.command("add_waypoint", {"x": 1.0, "y": 1.0})
        assert reply["ok"], reply

    run(test)


def test_another_mcc_editing_the_route_shows_up_by_polling() -> None:
    async def test(server: MccServer, robot: FakeRobot, link: RobotLink, events: list[Any]) -> None:
        async with await MccClient.connect("127.0.0.1", server.port) as other:
            await other.add_waypoint(*FRAME.to_latlon(5.0, 5.0))
        await until(lambda: len(link.telemetry.route) == 1, what="the polled route")
        assert any(e["type"] == "route" and len(e["points"]) == 1 for e in events)

    run(test)


def test_link_lost_then_reconnects_with_backoff() -> None:
    async def main() -> None:
        robot = FakeRobot(FakeRobotParams(start_lat_deg=LAT0, start_lon_deg=LON0))
        server = MccServer(robot, "127.0.0.1", 0)
        await server.start()
        port = server.port
        events: list[dict[str, Any]] = []
        link = RobotLink("127.0.0.1", port, Telemetry(), events.append, backoff=FAST)
        task = asyncio.create_task(link.run())
        try:
            await until(lambda: link.state == "connected", what="first connection")
            await server.close()
            await until(lambda: link.state == "lost", what="the loss to be seen")
            reply = await link.command("abort", {})
            assert reply["ok"] is False and "no link to the robot" in reply["text"]
            # The session ended (0.05 s), then failed attempts back off: 0.1, 0.2, 0.2 s…
            await until(lambda: link.failures >= 4, what="retries")
            lost = [e for e in events if e["type"] == "link" and e["state"] == "lost"]
            assert lost[0]["reason"] == "the robot closed the connection"
            assert "cannot connect to 127.0.0.1" in lost[-1]["reason"]
            assert [e["retry_in_s"] for e in lost[1:4]] == pytest.approx([0.1, 0.2, 0.2], abs=0.02)
            server2 = MccServer(robot, "127.0.0.1", port)
            await server2.start()
            try:
                await until(lambda: link.state == "connected", what="the reconnection")
                assert link.connects == 2 and link.failures == 0
                assert (await link.command("abort", {}))["ok"]
            finally:
                await server2.close()
        finally:
            task.cancel()
            with pytest.raises(asyncio.CancelledError):
                await task

    asyncio.run(main())


def test_unreachable_robot_is_reported_with_its_address() -> None:
    async def main() -> None:
        events: list[dict[str, Any]] = []
        link = RobotLink("127.0.0.1", 9, Telemetry(), events.append, backoff=FAST)
        task = asyncio.create_task(link.run())
        try:
            await until(lambda: link.failures >= 2, what="failed attempts")
        finally:
            task.cancel()
            with pytest.raises(asyncio.CancelledError):
                await task
        msg = link.link_message()
        assert msg["state"] == "lost" and msg["robot"] == "127.0.0.1:9"
        assert msg["reason"].startswith("cannot connect to 127.0.0.1:9")

    asyncio.run(main())
