"""The dashboard with several robots, over its WebSocket, against in-memory robots on 127.0.0.1:
one link per robot, every message tagged with its robot, commands aimed at one robot only, and
the fleet Abort sent to all (and answered per robot); the CLI's fleet arguments."""

from __future__ import annotations

import asyncio
import json
import re
import signal
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
from typing import Any

from websockets.asyncio.client import ClientConnection, connect

from altar.dashboard.app import Dashboard
from altar.dashboard.fleetview import RobotSpec
from altar.dashboard.link import Backoff
from altar.dashboard.serve import serve
from altar.fake_robot import FakeRobot
from altar.protocol import Mode
from altar.server import MccServer


async def _next(ws: ClientConnection, kind: str, **match: Any) -> dict[str, Any]:
    async with asyncio.timeout(5.0):
        while True:
            msg = json.loads(await ws.recv())
            if msg["type"] == kind and all(msg.get(k) == v for k, v in match.items()):
                return msg  # type: ignore[no-any-return]


async def _get(url: str) -> tuple[int, bytes]:
    def fetch() -> tuple[int, bytes]:
        try:
            with urllib.request.urlopen(url, timeout=5) as r:
                return r.status, r.read()
        except urllib.error.HTTPError as e:
            return e.code, e.read()

    return await asyncio.to_thread(fetch)


async def _cmd(ws: ClientConnection, id_: int, cmd: str, **args: Any) -> dict[str, Any]:
    await ws.send(json.dumps({"type": "cmd", "id": id_, "cmd": cmd, **args}))
    return await _next(ws, "reply", id=id_)


def test_two_robots_one_page_commands_reach_only_their_robot_and_abort_reaches_all() -> None:
    async def main() -> None:
        robots = {"a": FakeRobot(), "b": FakeRobot()}
        servers = {n: MccServer(r, "127.0.0.1", 0) for n, r in robots.items()}
        for s in servers.values():
            await s.start()
        # A third robot that is down: the fleet Abort says it was not reached.
        specs = [RobotSpec(n, "127.0.0.1", s.port) for n, s in servers.items()]
        down = MccServer(FakeRobot(), "127.0.0.1", 0)
        await down.start()
        specs.append(RobotSpec("c", "127.0.0.1", down.port))
        await down.close()
        dashboard = Dashboard(robots=specs, backoff=Backoff(0.05, 2.0, 0.2))
        ready: asyncio.Future[str] = asyncio.get_running_loop().create_future()
        web = asyncio.create_task(serve(dashboard, "127.0.0.1", 0, ready.set_result))
        try:
            url = await asyncio.wait_for(ready, 5.0)
            async with connect(url.replace("http", "ws") + "ws") as ws:
                await asyncio.wait_for(scenario(ws, robots, url), 20.0)
        finally:
            web.cancel()
            for s in servers.values():
                await s.close()

    async def scenario(ws: ClientConnection, robots: dict[str, FakeRobot], url: str) -> None:
        snap = [json.loads(await ws.recv()) for _ in range(3 * 4 + 1 + 1 + 3 + 1)]
        kinds = [(m["type"], m.get("robot_id")) for m in snap]
        assert kinds[:5] == [
            ("link", "a"),
            ("frame", None),
            ("route", "a"),
            ("history", "a"),
            ("telemetry", "a"),
        ]
        assert kinds[5:9] == [("link", "b"), ("route", "b"), ("history", "b"), ("telemetry", "b")]
        assert kinds[13:] == [("field", None)] + [("coverage", n) for n in "abc"] + [
            ("robots", None)
        ]
        rows = snap[-1]["robots"]
        assert [r["robot_id"] for r in rows] == ["a", "b", "c"]
        assert len({r["colour"] for r in rows}) == 3
        # Both live robots connect; their telemetry comes tagged.
        for name, first in (("a", snap[0]), ("b", snap[5])):
            if first["state"] != "connected":
                await _next(ws, "link", robot_id=name, state="connected")
        tel = await _next(ws, "telemetry", robot_id="b")
        while "pose" not in tel:
            tel = await _next(ws, "telemetry", robot_id="b")

        # A robot command without a robot is refused, not sent to the first one.
        r = await _cmd(ws, 1, "add_waypoint", x=0, y=4)
        assert not r["ok"] and "which robot?" in r["text"]
        r = await _cmd(ws, 2, "add_waypoint", x=0, y=4, robot_id="nope")
        assert not r["ok"] and "no robot 'nope'" in r["text"]
        assert len(robots["a"].waypoints()) == 0 and len(robots["b"].waypoints()) == 0
        # Aimed at b, it reaches b only.
        for i, y in enumerate((4.0, 9.0)):
            r = await _cmd(ws, 10 + i, "add_waypoint", x=0.0, y=y, robot_id="b")
            assert r["ok"] and r["robot_id"] == "b"
        r = await _cmd(ws, 12, "set_mode", mode="auto", robot_id="b")
        assert r["ok"], r
        assert len(robots["b"].waypoints()) == 2 and len(robots["a"].waypoints()) == 0
        assert robots["b"].mode() == Mode.AUTO and robots["a"].mode() == Mode.MANUAL
        row = await _next(ws, "robots")
        while row["robots"][1]["mode"] != "auto":
            row = await _next(ws, "robots")
        assert row["robots"][1]["route_points"] == 2 and row["robots"][0]["mode"] == "manual"
        # Each robot's route as CSV; the first robot's by default.
        for query, lines in (("?robot=b", 3), ("?robot=a", 1), ("", 1)):
            status, body = await _get(url + "api/route.csv" + query)
            assert status == 200 and len(body.decode().strip().splitlines()) == lines, query
        assert (await _get(url + "api/route.csv?robot=nope"))[0] == 404

        # The fleet Abort: each robot's answer; the one that is down is named.
        r = await _cmd(ws, 20, "fleet_abort")
        assert not r["ok"]
        assert [(p["robot_id"], p["ok"]) for p in r["per_robot"]] == [
            ("a", True),
            ("b", True),
            ("c", False),
        ]
        assert r["text"].startswith("NOT accepted by c: no link to the robot")
        assert robots["b"].mode() == Mode.MANUAL

    asyncio.run(main())


def _altar(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "altar.cli", *args],
        capture_output=True,
        text=True,
        timeout=30,
    )


def test_cli_names_bad_fleet_arguments(tmp_path: Any) -> None:
    field = tmp_path / "f.wkt"
    field.write_text("POLYGON ((9.986 57.0147, 9.9866 57.0147, 9.9866 57.015, 9.986 57.0147))")
    a = ("--robot", "a=127.0.0.1:7310")
    cases = [
        ((*a, "--robot", "a=127.0.0.1:7311"), "the name 'a' is given twice"),
        (("--robot", "a b=127.0.0.1:7310"), "letters, digits, - and _"),
        ((*a, "--width", "3"), "--width needs --field FILE"),
        ((*a, "--field", str(field), "--width", "-1"), "--width -1.0 must be a positive"),
    ]
    for args, expected in cases:
        r = _altar("dashboard", *args)
        assert r.returncode == 2 and expected in r.stderr, (args, r.stderr)
        assert len(r.stderr.strip().splitlines()) == 1, r.stderr


def test_demo_web_fleet_starts_its_robots_and_stops_them_all() -> None:
    r = _altar("demo-web", "--robots", "9")
    assert r.returncode == 2 and "--robots 9 is above 8" in r.stderr
    r = _altar("demo-web", "--robots", "2", "--scenario", "x.toml")
    assert r.returncode == 2 and "not --scenario" in r.stderr
    proc = subprocess.Popen(
        [sys.executable, "-m", "altar.cli", "demo-web", "--robots", "2", "--listen", "127.0.0.1:0"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert proc.stdout is not None
        text = ""
        deadline = time.monotonic() + 30.0
        while "open http" not in text:
            assert time.monotonic() < deadline, text
            line = proc.stdout.readline()
            assert line, text
            text += line
        found = re.findall(r"robot r\d \(serve-fake\) on 127\.0\.0\.1:(\d+)", text)
        ports = [int(p) for p in found]
        assert len(ports) == 2
        url = re.search(r"open (http://\S+)", text)[1]  # type: ignore[index]
        rows: list[dict[str, Any]] = []
        while not (len(rows) == 2 and all(r["link"] == "connected" for r in rows)):
            assert time.monotonic() < deadline, rows
            with urllib.request.urlopen(url + "api/state", timeout=5) as resp:
                rows = json.loads(resp.read())[-1]["robots"]
            time.sleep(0.05)
        assert [r["robot_id"] for r in rows] == ["r1", "r2"]
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=10) == 0
        for port in ports:
            try:
                socket.create_connection(("127.0.0.1", port), timeout=2).close()
            except ConnectionRefusedError:
                continue
            raise AssertionError(f"the robot on {port} outlived demo-web")
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
