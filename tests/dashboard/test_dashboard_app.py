"""The ASGI app on 127.0.0.1: the page, its vendored assets, its WebSocket, the CLI."""

from __future__ import annotations

import asyncio
import json
import re
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from collections.abc import Awaitable, Callable
from pathlib import Path
from typing import Any

import pytest
from websockets.asyncio.client import ClientConnection, connect

from altar.dashboard.app import STATIC_DIR, Dashboard
from altar.dashboard.link import Backoff
from altar.dashboard.serve import serve
from altar.fake_robot import FakeRobot
from altar.server import MccServer

VENDOR = STATIC_DIR / "vendor"


def run(test: Callable[[str, FakeRobot], Awaitable[None]], *, robot_up: bool = True) -> None:
    async def main() -> None:
        robot = FakeRobot()
        server = MccServer(robot, "127.0.0.1", 0)
        await server.start()
        port = server.port
        if not robot_up:
            await server.close()
        dashboard = Dashboard("127.0.0.1", port, backoff=Backoff(0.05, 2.0, 0.2))
        ready: asyncio.Future[str] = asyncio.get_running_loop().create_future()
        web = asyncio.create_task(serve(dashboard, "127.0.0.1", 0, ready.set_result))
        try:
            url = await asyncio.wait_for(ready, 5.0)
            await asyncio.wait_for(test(url, robot), 20.0)
        finally:
            web.cancel()
            with pytest.raises(asyncio.CancelledError):
                await web
            await server.close()

    asyncio.run(main())


async def get(url: str) -> tuple[int, str, bytes]:
    def fetch() -> tuple[int, str, bytes]:
        with urllib.request.urlopen(url, timeout=5) as r:
            return r.status, r.headers.get("content-type", ""), r.read()

    return await asyncio.to_thread(fetch)


async def next_of(ws: ClientConnection, kind: str, **match: Any) -> dict[str, Any]:
    async with asyncio.timeout(5.0):
        while True:
            msg = json.loads(await ws.recv())
            if msg["type"] == kind and all(msg.get(k) == v for k, v in match.items()):
                return msg  # type: ignore[no-any-return]


def test_page_and_vendored_assets_are_served_and_local_only() -> None:
    async def test(url: str, robot: FakeRobot) -> None:
        status, ctype, body = await get(url)
        assert status == 200 and ctype.startswith("text/html")
        html = body.decode()
        # Everything the page loads comes from this server: it works with no internet.
        assert not re.search(r"(src|href)=\"(https?:)?//", html)
        refs = re.findall(r"(?:src|href)=\"(/static/[^\"]+)\"", html)
        assert any("leaflet.js" in r for r in refs) and any("uPlot" in r for r in refs)
        for ref in refs:
            status, _, data = await get(url.rstrip("/") + ref)
            assert status == 200 and len(data) > 100, ref
        for js in ("app.js", "geo.js"):
            text = (STATIC_DIR / js).read_text()
            assert not re.search(r"https?://", text), f"{js} reaches outside"

    run(test)


def test_vendored_libraries_ship_their_licences() -> None:
    leaflet, uplot = VENDOR / "leaflet-1.9.4", VENDOR / "uplot-1.6.32"
    assert "BSD 2-Clause" in (leaflet / "LICENSE").read_text()
    assert "MIT License" in (uplot / "LICENSE").read_text()
    assert (leaflet / "leaflet.js").read_text().count("Leaflet 1.9.4") >= 1
    assert (uplot / "uPlot.iife.min.js").stat().st_size > 30_000


def test_websocket_snapshot_then_telemetry_and_commands() -> None:
    async def test(url: str, robot: FakeRobot) -> None:
        async with connect(url.replace("http", "ws") + "ws") as ws:
            first = [json.loads(await ws.recv()) for _ in range(7)]
            kinds = [m["type"] for m in first]
            assert kinds == ["link", "frame", "route", "history", "telemetry", "field", "coverage"]
            if first[0]["state"] != "connected":
                await next_of(ws, "link", state="connected")
            tel = await next_of(ws, "telemetry")
            while "pose" not in tel:
                tel = await next_of(ws, "telemetry")
            await ws.send(
                json.dumps({"type": "cmd", "id": 7, "cmd": "add_waypoint", "x": 0, "y": 4})
            )
            seen = []
            async with asyncio.timeout(5.0):
                while not (seen and seen[-1]["type"] == "reply"):
                    seen.append(json.loads(await ws.recv()))
            reply = seen[-1]
            assert reply["id"] == 7 and reply["ok"] is True and reply["cmd"] == "add_waypoint"
            # The route the robot now holds went out before the reply.
            route = next(m for m in seen if m["type"] == "route")
            assert [(p["x"], p["y"]) for p in route["points"]] == [(0.0, 4.0)]
            assert len(robot.waypoints()) == 1
            await ws.send(json.dumps({"type": "cmd", "id": 8, "cmd": "set_mode", "mode": "x"}))
            bad = await next_of(ws, "reply", id=8)
            assert bad["ok"] is False and "not auto, manual or calibrate" in bad["text"]
            await ws.send("not json")
            assert (await next_of(ws, "reply", id=None))["ok"] is False

    run(test)


def test_page_is_served_while_the_robot_is_down() -> None:
    async def test(url: str, robot: FakeRobot) -> None:
        status, _, _ = await get(url)
        assert status == 200
        async with connect(url.replace("http", "ws") + "ws") as ws:
            lost = await next_of(ws, "link", state="lost")
            assert "cannot connect" in lost["reason"]
            await ws.send(json.dumps({"type": "cmd", "id": 1, "cmd": "abort"}))
            reply = await next_of(ws, "reply", id=1)
            assert reply["ok"] is False and "no link to the robot" in reply["text"]

    run(test, robot_up=False)


def altar(*args: str, timeout: float = 20.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "altar.cli", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=Path(__file__).parent,
    )


def test_cli_names_bad_arguments() -> None:
    r = altar("dashboard", "--robot", "nowhere")
    assert r.returncode == 2 and "--robot 'nowhere' is not HOST:PORT" in r.stderr
    r = altar("dashboard", "--robot", "127.0.0.1:7310", "--origin", "91,10")
    assert r.returncode == 2 and "--origin '91,10' is outside" in r.stderr
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        r = altar("dashboard", "--robot", "127.0.0.1:7310", "--listen", f"127.0.0.1:{port}")
    assert r.returncode == 2 and f"cannot listen on 127.0.0.1:{port}" in r.stderr
    r = altar("demo-web", "--time-scale", "0")
    assert r.returncode == 2 and "--time-scale" in r.stderr
    assert "hold-to-drive" in altar("dashboard", "--help").stdout


def test_demo_web_starts_robot_and_dashboard_and_stops_both() -> None:
    proc = subprocess.Popen(
        [sys.executable, "-m", "altar.cli", "demo-web", "--listen", "127.0.0.1:0"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert proc.stdout is not None
        lines = []
        deadline = time.monotonic() + 30.0
        while not (lines and "open http" in lines[-1]):
            assert time.monotonic() < deadline, lines
            line = proc.stdout.readline()
            assert line, f"demo-web exited: {lines} {proc.stderr.read() if proc.stderr else ''}"
            lines.append(line)
        robot_port = int(re.search(r"robot \(robot\) on 127\.0\.0\.1:(\d+)", "".join(lines))[1])
        url = re.search(r"open (http://\S+)", lines[-1])[1]
        state: list[dict[str, Any]] = []
        while not (state and state[0]["state"] == "connected" and "pose" in state[4]):
            assert time.monotonic() < deadline, state
            with urllib.request.urlopen(url + "api/state", timeout=5) as r:
                state = json.loads(r.read())
            time.sleep(0.05)
        assert state[4]["pose"]["position_mode_name"] == "RTK fixed"
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=10) == 0
        with (
            pytest.raises(ConnectionRefusedError),
            socket.create_connection(("127.0.0.1", robot_port), timeout=2),
        ):
            pass  # the robot went with it
    finally:
        if proc.poll() is None:  # a failed check: stop it the way that also stops its robot
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


def test_demo_web_robot_does_not_outlive_a_killed_demo() -> None:
    proc = subprocess.Popen(
        [sys.executable, "-m", "altar.cli", "demo-web", "--fake", "--listen", "127.0.0.1:0"],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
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
        port = int(re.search(r"robot \(serve-fake\) on 127\.0\.0\.1:(\d+)", text)[1])
    finally:
        proc.kill()  # SIGKILL: no cleanup of its own runs
        proc.wait()
    deadline = time.monotonic() + 10.0
    while True:  # the robot gets SIGTERM from the kernel as its parent dies
        try:
            socket.create_connection(("127.0.0.1", port), timeout=1).close()
        except ConnectionRefusedError:
            break
        assert time.monotonic() < deadline, "the robot outlived demo-web"
        time.sleep(0.05)
