"""The dashboard in a real browser (headless chromium via Playwright), against a robot process.

One run per robot: the in-memory robot (`altar serve-fake`) and the simulated onboard runtime
(`altar robot --calibrated`). The page loads with no request leaving this machine; a command
refused because another MCC holds control is shown; three clicks make a three-waypoint route on
the robot; Auto moves the vehicle marker and fills the cross-track plot; Abort stops the vehicle
(checked through the protocol); hold-to-drive drives and stops on release; killing the robot makes
the page say the link is lost; restarting it on the same port makes the page reconnect.
Screenshots go to out/test-artifacts/.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
import re
import signal
import sys
import tempfile
import time
from collections.abc import Awaitable, Callable
from pathlib import Path
from typing import Any

import pytest

from altar.client import MccClient
from altar.geo import LocalFrame
from altar.protocol import DifferentialStatus, Mode, SensorId

BROWSER_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]


async def launch(pw: Any, tmp: Path, chromium: Path, height: int = 860, **kw: Any) -> Any:
    """Headless Chromium with its own profile under tmp, 1400 px wide."""
    return await pw.chromium.launch_persistent_context(
        str(tmp / "profile"),
        executable_path=str(chromium),
        headless=True,
        args=BROWSER_ARGS,
        viewport={"width": 1400, "height": height},
        **kw,
    )


ROBOTS = {
    "serve-fake": (["serve-fake"], r"listening on (\S+):(\d+)"),
    "robot": (["robot", "--calibrated"], r"MCC port open on (\S+):(\d+)"),
}


async def start(args: list[str], ready: str, log: Path, timeout_s: float = 30.0) -> tuple[Any, str]:
    """Start `altar ARGS…`; returns the process and the first match of `ready` on its stdout."""
    err = log.open("wb")
    proc = await asyncio.create_subprocess_exec(
        sys.executable, "-m", "altar.cli", *args, stdout=asyncio.subprocess.PIPE, stderr=err
    )
    err.close()
    assert proc.stdout is not None
    async with asyncio.timeout(timeout_s):
        while True:
            line = (await proc.stdout.readline()).decode()
            if not line:
                raise AssertionError(f"altar {args[0]} exited: {log.read_text()[-2000:]}")
            m = re.search(ready, line)
            if m:
                return proc, m.group(0)


async def stop(proc: Any) -> None:
    if proc.returncode is None:
        with contextlib.suppress(ProcessLookupError):
            proc.terminate()
        try:
            await asyncio.wait_for(proc.wait(), 5.0)
        except TimeoutError:
            proc.kill()
            await proc.wait()


async def until(cond: Callable[[], Awaitable[bool]], timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not await cond():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")
        await asyncio.sleep(0.05)


class Observer:
    """A second MCC client, to check through the protocol what the page made the robot do."""

    def __init__(self, client: MccClient) -> None:
        self.client = client
        self.speed: float | None = None
        self._task = asyncio.create_task(self._read())

    async def _read(self) -> None:
        async for item in self.client.statuses():
            if isinstance(item.status, DifferentialStatus):
                self.speed = item.status.linear_mps

    @classmethod
    async def connect(cls, host: str, port: int) -> Observer:
        obs = cls(await MccClient.connect(host, port))
        await obs.client.subscribe(SensorId.DIFFERENTIAL, hz=20)
        return obs

    async def close(self) -> None:
        self._task.cancel()
        await self.client.close()


@pytest.mark.parametrize("robot_kind", list(ROBOTS))
def test_mission_control_in_the_browser(robot_kind: str, chromium: Path, artifacts: Path) -> None:
    from playwright.async_api import async_playwright

    async def main() -> None:
        tmp = Path(tempfile.mkdtemp(prefix="altar-dash-"))
        args, ready = ROBOTS[robot_kind]
        robot, line = await start([*args, "--listen", "127.0.0.1:0"], ready, tmp / "robot.log")
        host, port_text = line.rsplit(" ", 1)[1].rsplit(":", 1)
        port = int(port_text)
        dash = None
        try:
            dash, line = await start(
                ["dashboard", "--robot", f"{host}:{port}", "--listen", "127.0.0.1:0"],
                r"http://127\.0\.0\.1:\d+/",
                tmp / "dashboard.log",
            )
            url = line
            async with async_playwright() as pw:
                ctx = await launch(pw, tmp, chromium)
                try:
                    await scenario(ctx, url, robot, host, port, tmp)
                finally:
                    page = ctx.pages[0] if ctx.pages else None
                    if page is not None:
                        with contextlib.suppress(Exception):
                            await page.screenshot(
                                path=str(artifacts / f"dashboard-{robot_kind}-end.png")
                            )
                    await ctx.close()
        finally:
            if dash is not None:
                await stop(dash)
            await stop(robot)

    async def scenario(ctx: Any, url: str, robot: Any, host: str, port: int, tmp: Path) -> None:
        page = ctx.pages[0] if ctx.pages else await ctx.new_page()
        errors: list[str] = []
        foreign: list[str] = []
        page.on("pageerror", lambda e: errors.append(str(e)))
        origin = url.rstrip("/")
        ws_origin = origin.replace("http://", "ws://")

        def on_request(req: Any) -> None:
            if not (req.url.startswith((origin, ws_origin)) or req.url.startswith("data:")):
                foreign.append(req.url)

        page.on("request", on_request)
        await page.goto(url)
        await page.wait_for_function(
            "window.altar && window.altar.vehicle() !== null", timeout=10_000
        )
        st = await page.evaluate("({o: window.altar.st.origin, p: window.altar.st.tel.pose})")
        frame = LocalFrame.at(st["o"]["lat"], st["o"]["lon"])
        vx, vy, th = st["p"]["x"], st["p"]["y"], st["p"]["heading_rad"]
        box = await page.locator("#map").bounding_box()
        assert box is not None

        async def at(x: float, y: float) -> tuple[float, float]:
            pt = await page.evaluate(f"window.altar.toContainer({x}, {y})")
            return box["x"] + pt["x"], box["y"] + pt["y"]

        def ahead(f: float, left: float) -> tuple[float, float]:
            return (
                vx + f * math.cos(th) - left * math.sin(th),
                vy + f * math.sin(th) + left * math.cos(th),
            )

        # The cursor readout's lat/lon match the robot-side conversion to ~1 cm.
        await page.mouse.move(*await at(*ahead(6.0, 3.0)))
        text = await page.inner_text("#readout")
        m = re.match(r"x (\S+) m, y (\S+) m · (\S+)°, (\S+)°", text)
        assert m, text
        lat, lon = frame.to_latlon(float(m[1]), float(m[2]))
        assert (float(m[3]), float(m[4])) == pytest.approx((lat, lon), abs=2e-7)

        # Another MCC holds control: the click is refused, and the page says so plainly.
        other = await MccClient.connect(host, port)
        await other.clear_waypoints()
        await page.mouse.click(*await at(*ahead(3.0, 0.0)))
        toast = page.locator("#toast")
        await toast.wait_for(state="visible", timeout=5000)
        assert "REFUSED" in await toast.inner_text()
        assert "another MCC may hold control" in await toast.inner_text()
        await other.close()

        obs = await Observer.connect(host, port)
        try:
            targets = [ahead(3.0, 0.0), ahead(8.0, 0.0), ahead(11.0, 4.0)]
            for x, y in targets:
                await page.mouse.click(*await at(x, y))
            await page.wait_for_function("window.altar.st.route.length === 3", timeout=5000)
            wps = (await obs.client.get_waypoints()).points
            assert len(wps) == 3
            for (x, y), wp in zip(targets, wps, strict=True):
                wx, wy = frame.to_local(*wp)
                assert math.hypot(wx - x, wy - y) < 0.1  # a pixel at the default zoom is 6 cm

            start_xy = await page.evaluate("window.altar.vehicle()")
            await page.click("#mode-auto")
            await until(
                lambda: _is(obs.client.get_mode(), Mode.AUTO), 5.0, "the robot to be in auto"
            )
            moved = (
                "([x, y]) => { const v = window.altar.vehicle();"
                " return Math.hypot(v.lng - x, v.lat - y) > 1.5; }"
            )
            await page.wait_for_function(
                moved, arg=[start_xy["lng"], start_xy["lat"]], timeout=15_000
            )
            await page.wait_for_function("window.altar.plotPoints() >= 5", timeout=10_000)
            assert (await page.inner_text("#g-segment")) != "none"
            await page.screenshot(path=str(artifacts / f"dashboard-{robot_kind}-auto.png"))
            assert obs.speed is not None and obs.speed > 0.2

            # One click on Abort: mode manual, vehicle stopped, seen through the protocol.
            await page.click("#abort")
            await until(
                lambda: _is(obs.client.get_mode(), Mode.MANUAL), 3.0, "mode manual after Abort"
            )
            await until(lambda: _done(abs(obs.speed or 0.0) < 0.05), 3.0, "the vehicle to stop")
            await page.locator("#log li.ok", has_text="ABORT: accepted").wait_for(timeout=3000)

            # Hold-to-drive: moves while the key is held, stops on release.
            await page.locator("#map").focus()
            await page.keyboard.down("ArrowUp")
            await until(lambda: _done((obs.speed or 0.0) > 0.3), 5.0, "driving while held")
            await page.keyboard.up("ArrowUp")
            await until(lambda: _done(abs(obs.speed or 0.0) < 0.05), 3.0, "stop on release")
        finally:
            await obs.close()

        # Kill the robot: the page says the link is lost.
        robot.send_signal(signal.SIGKILL)
        await robot.wait()
        await page.wait_for_selector("body[data-link='lost']", timeout=5000)
        banner = await page.inner_text("#banner")
        assert "Link to the robot lost" in banner and f"{host}:{port}" in banner
        assert "LINK LOST" in await page.inner_text("#link-pill")
        await page.screenshot(path=str(artifacts / f"dashboard-{robot_kind}-lost.png"))

        # The robot comes back on the same port: the link reconnects by itself (backoff ≤ 5 s).
        args, ready = ROBOTS[robot_kind]
        again, _ = await start([*args, "--listen", f"{host}:{port}"], ready, tmp / "robot2.log")
        try:
            await page.wait_for_selector("body[data-link='connected']", timeout=10_000)
            assert await page.locator("#banner").is_hidden()
        finally:
            await stop(again)
        assert foreign == [], f"the page reached outside: {foreign}"
        assert errors == [], f"page errors: {errors}"

    asyncio.run(main())


async def _is(value: Awaitable[int], expected: int) -> bool:
    return await value == expected


async def _done(flag: bool) -> bool:
    return flag


def test_calibration_run_from_the_page(chromium: Path, artifacts: Path) -> None:
    """Uncalibrated robot: Auto is refused and the page says why; Calibrate plus holding ▲ at
    2.5 m/s completes the calibration run (the robot switches itself to manual), then Auto is
    accepted. The in-memory robot's clock runs 5x the wall; the dead-man counts wall seconds."""
    from playwright.async_api import async_playwright

    async def main() -> None:
        tmp = Path(tempfile.mkdtemp(prefix="altar-dash-"))
        args = ["serve-fake", "--uncalibrated", "--time-scale", "5", "--listen", "127.0.0.1:0"]
        robot, line = await start(args, ROBOTS["serve-fake"][1], tmp / "robot.log")
        hostport = line.rsplit(" ", 1)[1]
        dash = None
        try:
            dash, url = await start(
                ["dashboard", "--robot", hostport, "--listen", "127.0.0.1:0"],
                r"http://127\.0\.0\.1:\d+/",
                tmp / "dashboard.log",
            )
            async with async_playwright() as pw:
                ctx = await launch(pw, tmp, chromium)
                try:
                    page = ctx.pages[0] if ctx.pages else await ctx.new_page()
                    await page.goto(url)
                    await page.wait_for_function("window.altar && window.altar.vehicle() !== null")
                    await page.locator("#g-cal", has_text="NONE").wait_for(timeout=5000)
                    await page.click("#mode-auto")
                    toast = page.locator("#toast", has_text="heading calibration")
                    await toast.wait_for(timeout=5000)
                    assert "REFUSED" in await toast.inner_text()
                    await page.click("#mode-calibrate")
                    await page.locator("#mode-pill", has_text="calibrate").wait_for(timeout=5000)
                    await page.evaluate(
                        "(() => { const s = document.getElementById('speed');"
                        " s.value = 2.5; s.dispatchEvent(new Event('input')); })()"
                    )
                    await page.locator("#map").focus()
                    await page.keyboard.down("ArrowUp")
                    await page.locator("#g-cal", has_text="valid").wait_for(timeout=15_000)
                    await page.keyboard.up("ArrowUp")
                    await page.locator("#mode-pill", has_text="manual").wait_for(timeout=5000)
                    await page.click("#mode-auto")
                    await page.locator("#log li.ok", has_text="set mode auto: accepted").wait_for(
                        timeout=5000
                    )
                    await page.screenshot(path=str(artifacts / "dashboard-calibrated.png"))
                finally:
                    await ctx.close()
        finally:
            if dash is not None:
                await stop(dash)
            await stop(robot)

    asyncio.run(main())
