"""The fleet view in a real browser (headless chromium via Playwright) against three in-memory
robots (`altar serve-fake`, side by side on 127.0.0.1), with one dashboard connected to all three.

The robots appear in the list and on the map in three colours; routes clicked for the selected
robot reach that robot only (checked through the protocol); a third robot is driven by another
MCC, as `altar fleet run` would; the three markers move and leave trails, coverage is painted in
each robot's colour, and the one ABORT ALL stops all three, the log saying which accepted.
Screenshots go to out/test-artifacts/.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import math
import signal
import tempfile
from pathlib import Path
from typing import Any

from test_dashboard_browser import Observer, _done, _is, launch, start, stop, until

from altar.geo import LocalFrame
from altar.protocol import Mode

ORIGIN = (57.0147, 9.986)
FRAME = LocalFrame.at(*ORIGIN)
#: Where each robot stands (local m); serve-fake's robots face north.
STARTS = {"a": (0.0, 0.0), "b": (8.0, 0.0), "c": (16.0, 0.0)}
LEGS = (6.0, 22.0)  # each robot's two waypoints, metres north of its start


def _field(path: Path) -> Path:
    pts = [(-6.0, -6.0), (22.0, -6.0), (22.0, 30.0), (-6.0, 30.0), (-6.0, -6.0)]
    coords = [[lon, lat] for lat, lon in (FRAME.to_latlon(x, y) for x, y in pts)]
    path.write_text(json.dumps({"type": "Polygon", "coordinates": [coords]}), encoding="utf-8")
    return path


def test_fleet_view_in_the_browser(chromium: Path, artifacts: Path) -> None:
    from playwright.async_api import async_playwright

    tmp = Path(tempfile.mkdtemp(prefix="altar-dash-fleet-"))
    field = _field(tmp / "field.geojson")

    async def main() -> None:
        robots: dict[str, Any] = {}
        ports: dict[str, int] = {}
        dash = None
        try:
            for name, (x, y) in STARTS.items():
                lat, lon = FRAME.to_latlon(x, y)
                args = ["serve-fake", "--time-scale", "1.5", "--listen", "127.0.0.1:0"]
                robots[name], line = await start(
                    [*args, "--start", f"{lat!r},{lon!r}"],
                    r"listening on (\S+):(\d+)",
                    tmp / f"{name}.log",
                )
                ports[name] = int(line.rsplit(":", 1)[1])
            fleet = [a for n, p in ports.items() for a in ("--robot", f"{n}=127.0.0.1:{p}")]
            dash, url = await start(
                [
                    *("dashboard", *fleet, "--listen", "127.0.0.1:0"),
                    *("--origin", f"{ORIGIN[0]},{ORIGIN[1]}", "--field", str(field)),
                    *("--width", "2"),
                ],
                r"http://127\.0\.0\.1:\d+/",
                tmp / "dashboard.log",
            )
            async with async_playwright() as pw:
                ctx = await launch(pw, tmp, chromium)
                try:
                    await scenario(ctx, url, ports, robots)
                finally:
                    page = ctx.pages[0] if ctx.pages else None
                    if page is not None:
                        with contextlib.suppress(Exception):
                            await page.screenshot(path=str(artifacts / "dashboard-fleet-end.png"))
                    await ctx.close()
        finally:
            if dash is not None:
                await stop(dash)
            for proc in robots.values():
                await stop(proc)

    async def scenario(ctx: Any, url: str, ports: dict[str, int], procs: dict[str, Any]) -> None:
        page = ctx.pages[0] if ctx.pages else await ctx.new_page()
        errors: list[str] = []
        foreign: list[str] = []
        page.on("pageerror", lambda e: errors.append(str(e)))
        origin = url.rstrip("/")
        page.on(
            "request",
            lambda r: (
                None
                if r.url.startswith((origin, origin.replace("http", "ws"), "data:"))
                else foreign.append(r.url)
            ),
        )
        await page.goto(url)
        # Three robots in the list and on the map, each in its own colour.
        await page.wait_for_function("window.altar.markers().length === 3", timeout=10_000)
        await page.locator("#robot-rows tr").nth(2).wait_for(timeout=5000)
        names = await page.eval_on_selector_all(
            "#robot-rows tr", "rows => rows.map(r => r.dataset.robot)"
        )
        assert names == ["a", "b", "c"]
        rows = await page.evaluate("window.altar.st.rows")
        markers = {m["id"]: m for m in await page.evaluate("window.altar.markers()")}
        fills = {n: markers[n]["fill"] for n in names}
        assert fills == {r["robot_id"]: r["colour"] for r in rows}
        assert len(set(fills.values())) == 3
        for n, (x, y) in STARTS.items():
            assert math.hypot(markers[n]["x"] - x, markers[n]["y"] - y) < 0.5
        assert "ABORT ALL" in await page.inner_text("#abort")

        obs = {n: await Observer.connect("127.0.0.1", p) for n, p in ports.items()}
        try:
            box = await page.locator("#map").bounding_box()
            assert box is not None

            async def click_at(x: float, y: float) -> None:
                pt = await page.evaluate(f"window.altar.toContainer({x}, {y})")
                await page.mouse.click(box["x"] + pt["x"], box["y"] + pt["y"])

            # b, then a: select it in the list, click its route, Auto. Each reaches its robot only.
            for n in ("b", "a"):
                await page.click(f"#robot-rows tr[data-robot='{n}']")
                await page.locator("#sel-name", has_text=f"selected: {n}").wait_for(timeout=3000)
                x0 = STARTS[n][0]
                for leg in LEGS:
                    await click_at(x0, leg)
                await page.wait_for_function("window.altar.st.route.length === 2", timeout=5000)
                wps = (await obs[n].client.get_waypoints()).points
                assert len(wps) == 2
                for leg, wp in zip(LEGS, wps, strict=True):
                    wx, wy = FRAME.to_local(*wp)
                    assert math.hypot(wx - x0, wy - leg) < 0.1
                await page.click("#mode-auto")
                await until(lambda n=n: _is(obs[n].client.get_mode(), Mode.AUTO), 5.0, f"{n} auto")
                await page.locator("#log li.ok", has_text=f"{n}: set mode auto: accepted").wait_for(
                    timeout=3000
                )
            assert len((await obs["c"].client.get_waypoints()).points) == 0
            assert await obs["c"].client.get_mode() == Mode.MANUAL
            assert len((await obs["a"].client.get_waypoints()).points) == 2

            # c is driven by another MCC (as `altar fleet run` would): it holds c's control.
            for leg in LEGS:
                await obs["c"].client.add_waypoint(*FRAME.to_latlon(STARTS["c"][0], leg))
            await obs["c"].client.set_mode(Mode.AUTO)

            moved = (
                "starts => window.altar.markers().every(m =>"
                " Math.hypot(m.x - starts[m.id][0], m.y - starts[m.id][1]) > 5 && m.trail > 30)"
            )
            await page.wait_for_function(moved, arg=STARTS, timeout=15_000)
            painted = (
                "() => { const f = window.altar.coverageFills();"
                " return ['a', 'b', 'c'].every(n => f.some(([id]) => id === n)); }"
            )
            await page.wait_for_function(painted, timeout=10_000)
            cover = await page.evaluate("window.altar.coverageFills()")
            assert all(fill == fills[n] for n, fill in cover)
            await page.evaluate("document.querySelector('aside').scrollTop = 0")
            await page.screenshot(path=str(artifacts / "dashboard-fleet-driving.png"))
            # The list updates its rows in place (a row replaced under the mouse loses clicks).
            await page.evaluate("window.rowB = document.querySelector('tr[data-robot=\"b\"]')")
            cells = "document.querySelector('tr[data-robot=\"b\"]').children[6].textContent"
            area = await page.evaluate(cells)
            await page.wait_for_function(f"{cells} !== {json.dumps(area)}", timeout=5000)
            assert await page.evaluate(
                "document.querySelector('tr[data-robot=\"b\"]') === window.rowB"
            )
            ctl = await page.eval_on_selector_all(
                "#robot-rows tr", "rows => rows.map(r => r.children[4].textContent)"
            )
            assert ctl == ["here", "here", "other"]  # c is held by the other MCC
            # Selected by a click on its marker, c refuses this page's commands (the other MCC
            # holds its control), and the page says so.
            c_at = next(m for m in await page.evaluate("window.altar.markers()") if m["id"] == "c")
            await click_at(c_at["x"], c_at["y"])
            await page.locator("#sel-name", has_text="selected: c").wait_for(timeout=3000)
            assert len((await obs["c"].client.get_waypoints()).points) == 2  # no waypoint added
            await page.click("#mode-manual")
            toast = page.locator("#toast", has_text="c: set mode manual REFUSED")
            await toast.wait_for(timeout=5000)
            assert "another MCC may hold control" in await toast.inner_text()
            assert await obs["c"].client.get_mode() == Mode.AUTO
            for n in names:
                await until(lambda n=n: _done((obs[n].speed or 0.0) > 0.5), 5.0, f"{n} driving")

            # One ABORT ALL: every robot manual and stopped; the log says each accepted.
            await page.click("#abort")
            for n in names:
                await until(lambda n=n: _is(obs[n].client.get_mode(), Mode.MANUAL), 3.0, n)
                await until(lambda n=n: _done(abs(obs[n].speed or 0.0) < 0.05), 3.0, f"{n} stop")
            for n in names:
                await page.locator("#log li.ok", has_text=f"ABORT ALL → {n}: accepted").wait_for(
                    timeout=3000
                )
            await page.locator(
                "#log li.ok", has_text="ABORT ALL: accepted by all 3 robots (a, b, c)"
            ).wait_for(timeout=3000)
        finally:
            for o in obs.values():
                await o.close()

        # c goes away: its row and the banner say so; the selected robot's page stays live.
        await page.click("#robot-rows tr[data-robot='a']")
        procs["c"].send_signal(signal.SIGKILL)
        await procs["c"].wait()
        await page.locator("#robot-rows tr[data-robot='c'] td.bad", has_text="lost").wait_for(
            timeout=5000
        )
        banner = await page.inner_text("#banner")
        assert f"Link to the robot c lost (127.0.0.1:{ports['c']})" in banner
        assert "robot a" not in banner and "robot b" not in banner
        assert await page.evaluate("document.body.dataset.link") == "connected"
        links = await page.eval_on_selector_all(
            "#robot-rows tr", "rows => rows.map(r => r.children[3].textContent)"
        )
        assert links[:2] == ["connected", "connected"]
        assert links[2] in ("lost", "connecting")  # c's link retries with backoff
        assert foreign == [], f"the page reached outside: {foreign}"
        assert errors == [], f"page errors: {errors}"

    asyncio.run(main())
