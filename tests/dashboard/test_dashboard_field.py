"""Field work in the dashboard, in Chromium, against the simulated robot (`altar robot`).

The robot runs with a geofence, which the dashboard (`--geofence`) draws. The page loads a field
file from the picker and by drag and drop, shows boundary, headlands and rows, plans it again
with the form's width, angle and pattern; a route CSV is loaded, sent, one waypoint dragged and
one deleted (each clears and resends, checked through the protocol), and saved back as CSV; then
the plan is sent and driven in auto: an edit is refused with an explanation, coverage is painted
as the robot drives, and the page shows "route complete" at the end.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import math
import tempfile
from pathlib import Path
from typing import Any

import pytest
from test_dashboard_browser import launch, start, stop, until

from altar.client import MccClient
from altar.geo import LocalFrame
from altar.mission.routefile import parse_route
from altar.protocol import Mode

ORIGIN = (57.0147, 9.986)  # the simulated robot's default world: at the origin, facing east
FRAME = LocalFrame.at(*ORIGIN)


def _rect(path: Path, x0: float, y0: float, x1: float, y1: float) -> Path:
    pts = [(x0, y0), (x1, y0), (x1, y1), (x0, y1), (x0, y0)]
    coords = [[lon, lat] for lat, lon in (FRAME.to_latlon(x, y) for x, y in pts)]
    path.write_text(json.dumps({"type": "Polygon", "coordinates": [coords]}), encoding="utf-8")
    return path


def _route(path: Path, pts: list[tuple[float, float]]) -> Path:
    lines = ["lat,lon"] + [",".join(map(repr, FRAME.to_latlon(x, y))) for x, y in pts]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


async def _robot_route(c: MccClient) -> list[tuple[float, float]]:
    return [FRAME.to_local(*p) for p in (await c.get_waypoints()).points]


def test_field_work_in_the_browser(chromium: Path, artifacts: Path) -> None:
    from playwright.async_api import async_playwright

    tmp = Path(tempfile.mkdtemp(prefix="altar-dash-field-"))
    field = _rect(tmp / "field.geojson", -2.0, -2.0, 22.0, 8.0)  # 24 m × 10 m round the robot
    other = _rect(tmp / "other.geojson", -2.0, -2.0, 30.0, 10.0)
    route = _route(tmp / "route.csv", [(2.0, 0.0), (8.0, 0.0), (12.0, 3.0)])

    async def main() -> None:
        robot, line = await start(
            [
                *("robot", "--calibrated", "--time-scale", "5", "--listen", "127.0.0.1:0"),
                *("--geofence", str(field), "--geofence-margin", "1.0"),
            ],
            r"MCC port open on (\S+):(\d+)",
            tmp / "robot.log",
        )
        host, port = line.rsplit(" ", 1)[1].rsplit(":", 1)
        dash = None
        try:
            dash, url = await start(
                [
                    *("dashboard", "--robot", f"{host}:{port}", "--listen", "127.0.0.1:0"),
                    *("--geofence", str(field), "--geofence-margin", "1.0"),
                ],
                r"http://127\.0\.0\.1:\d+/",
                tmp / "dashboard.log",
            )
            async with async_playwright() as pw:
                ctx = await launch(pw, tmp, chromium, 900, accept_downloads=True)
                try:
                    c = await MccClient.connect(host, int(port))
                    try:
                        await scenario(ctx, url, c)
                    finally:
                        await c.close()
                finally:
                    page = ctx.pages[0] if ctx.pages else None
                    if page is not None:
                        with contextlib.suppress(Exception):
                            await page.screenshot(path=str(artifacts / "dashboard-field-end.png"))
                    await ctx.close()
        finally:
            if dash is not None:
                await stop(dash)
            await stop(robot)

    async def scenario(ctx: Any, url: str, c: MccClient) -> None:
        page = ctx.pages[0] if ctx.pages else await ctx.new_page()
        errors: list[str] = []
        page.on("pageerror", lambda e: errors.append(str(e)))
        await page.goto(url)
        await page.wait_for_function("window.altar && window.altar.vehicle() !== null")
        info = "window.altar.fieldInfo()"
        # The robot's geofence, drawn from --geofence.
        await page.wait_for_function(f"{info}.fence === 1", timeout=5000)

        # A field from the picker: boundary, headlands and rows, planned with the form.
        await page.fill("#plan-width", "4")
        await page.set_input_files("#field-file", str(field))
        await page.wait_for_function(f"{info}.rows > 0 && {info}.headlands > 0", timeout=20_000)
        assert (await page.evaluate(info))["boundary"] == 1
        assert "field.geojson" in (await page.text_content("#field-name") or "")

        # Another by drag and drop onto the map.
        await page.evaluate(
            """([name, text]) => {
                const dt = new DataTransfer();
                dt.items.add(new File([text], name, { type: "application/geo+json" }));
                const el = document.getElementById("map");
                for (const type of ["dragover", "drop"]) {
                    const init = { dataTransfer: dt, bubbles: true, cancelable: true };
                    el.dispatchEvent(new DragEvent(type, init));
                }
            }""",
            ["other.geojson", other.read_text(encoding="utf-8")],
        )
        await page.wait_for_function(
            "document.getElementById('field-name').textContent.includes('other.geojson')"
        )
        # Back to the first field, planned from the page: angle and pattern as asked.
        await page.set_input_files("#field-file", str(field))
        await page.wait_for_function(
            "document.getElementById('field-name').textContent.includes('field.geojson')"
        )
        await page.fill("#plan-angle", "90")
        await page.select_option("#plan-pattern", "boustrophedon")
        await page.click("#plan")
        await page.locator("#log li.ok", has_text="plan the field:").wait_for(timeout=20_000)
        summary = await page.inner_text("#plan-summary")
        assert "at 90.0° (boustrophedon)" in summary, summary
        planned = (await page.evaluate(info))["draft"]

        # A route CSV: loaded, sent; one waypoint dragged, one deleted; saved back.
        await page.set_input_files("#route-file", str(route))
        await page.wait_for_function(f"{info}.draft === 3")
        await page.click("#send-route")
        await page.wait_for_function("window.altar.st.route.length === 3", timeout=10_000)
        got = await _robot_route(c)
        assert len(got) == 3 and math.dist(got[1], (8.0, 0.0)) < 0.01
        box = await page.locator("#map").bounding_box()
        assert box is not None

        async def at(x: float, y: float) -> tuple[float, float]:
            pt = await page.evaluate(f"window.altar.toContainer({x}, {y})")
            return box["x"] + pt["x"], box["y"] + pt["y"]

        await page.evaluate("window.altar.map.setView([0, 6], 4, { animate: false })")
        await page.uncheck("#follow")
        await page.uncheck("#click-adds")
        sx, sy = await at(8.0, 0.0)
        tx, ty = await at(8.0, 4.0)
        await page.mouse.move(sx, sy)
        await page.mouse.down()
        await page.mouse.move(tx, ty, steps=8)
        await page.mouse.up()
        await page.locator("#log li.ok", has_text="move waypoint 2").wait_for(timeout=10_000)
        got = await _robot_route(c)
        assert len(got) == 3 and math.dist(got[1], (8.0, 4.0)) < 0.15  # a pixel is 6 cm
        await page.mouse.click(*await at(12.0, 3.0), button="right")
        await page.locator("#log li.ok", has_text="delete waypoint 3").wait_for(timeout=10_000)
        got = await _robot_route(c)
        assert len(got) == 2 and math.dist(got[0], (2.0, 0.0)) < 0.01
        async with page.expect_download() as dl:
            await page.click("#save-route")
        saved = Path(await (await dl.value).path())
        pts = parse_route(saved.read_text(encoding="utf-8"), "route.csv")
        held = (await c.get_waypoints()).points
        assert len(pts) == len(held) == 2
        for a, b in zip(pts, held, strict=True):
            assert a == pytest.approx(b, abs=1e-8)

        # The plan again, sent and driven: edits are refused in auto, coverage is painted.
        await page.click("#plan")
        await page.wait_for_function(f"{info}.draft === {planned}", timeout=20_000)
        await page.click("#send-route")
        await page.wait_for_function(f"window.altar.st.route.length === {planned}", timeout=10_000)
        await page.evaluate("window.altar.map.setView([3, 10], 4, { animate: false })")
        await page.click("#mode-auto")
        await until(lambda: _is(c.get_mode(), Mode.AUTO), 5.0, "auto")
        await page.wait_for_selector("body[data-route='driving']", timeout=10_000)
        wp = (await page.evaluate("window.altar.st.route"))[-1]
        await page.mouse.click(*await at(wp["x"], wp["y"]), button="right")
        toast = page.locator("#toast")
        await toast.wait_for(state="visible", timeout=5000)
        assert "REFUSED" in await toast.inner_text()
        assert "driving this route in auto" in await toast.inner_text()
        assert len((await c.get_waypoints()).points) == planned
        await page.wait_for_function(f"{info}.coverage > 0", timeout=15_000)
        await page.screenshot(path=str(artifacts / "dashboard-field-driving.png"))
        await page.wait_for_selector("#route-pill:not([hidden])", timeout=60_000)
        assert await page.inner_text("#route-pill") == "route complete"
        await asyncio.sleep(0.8)  # the last strips (sent twice a second)
        ratio = (await page.evaluate(info))["ratio"]
        assert ratio is not None and ratio > 0.6, ratio
        assert "% of the field" in await page.inner_text("#f-coverage")
        await page.screenshot(path=str(artifacts / "dashboard-field-complete.png"))
        assert errors == [], f"page errors: {errors}"

    asyncio.run(main())


async def _is(value: Any, expected: int) -> bool:
    return await value == expected
