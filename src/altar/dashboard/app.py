"""The dashboard's ASGI app: one page, its static files, and a WebSocket for live data.

The page is served at once, whatever the link to the robot is doing. Each WebSocket gets, on
connecting, the link state, the map frame, the route and the history (trail, cross-track plot);
then events as they happen and the live telemetry at most 10 times a second. The page's commands
come back over the same socket as `{"type": "cmd", "id": N, "cmd": NAME, ...args}` and are each
answered `{"type": "reply", "id": N, "ok": ..., "text": ...}`.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import time
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from pathlib import Path
from ssl import SSLContext
from typing import Any

from starlette.applications import Starlette
from starlette.requests import Request
from starlette.responses import FileResponse, JSONResponse, Response
from starlette.routing import Mount, Route, WebSocketRoute
from starlette.staticfiles import StaticFiles
from starlette.websockets import WebSocket, WebSocketDisconnect

from altar.dashboard.fieldview import FieldError, FieldView, PlanError, PlanForm, RouteFileError
from altar.dashboard.link import Backoff, RobotLink
from altar.dashboard.telemetry import Telemetry
from altar.field.plan import WORKING_KINDS as WORKING
from altar.fieldwork.fence import Geofence
from altar.mission.routefile import route_csv
from altar.runtime.planner_node import PlannerConfig

log = logging.getLogger("altar.dashboard")

STATIC_DIR = Path(__file__).with_name("static")
#: Live telemetry to each page at most this often (s).
TELEMETRY_PERIOD_S = 0.1
#: Events queued for one page before the oldest are dropped (a page that stopped reading).
CLIENT_QUEUE = 2000
#: Coverage strips go to the pages this often (s).
COVERAGE_PERIOD_S = 0.5
#: Page commands the dashboard runs itself (field work); the others go to the robot.
FIELD_COMMANDS = frozenset({"load_field", "plan", "load_route", "send_route"})


class Hub:
    """Fan-out of events to every connected page."""

    def __init__(self) -> None:
        self._queues: set[asyncio.Queue[dict[str, Any]]] = set()

    def join(self) -> asyncio.Queue[dict[str, Any]]:
        q: asyncio.Queue[dict[str, Any]] = asyncio.Queue(CLIENT_QUEUE)
        self._queues.add(q)
        return q

    def leave(self, q: asyncio.Queue[dict[str, Any]]) -> None:
        self._queues.discard(q)

    def publish(self, msg: dict[str, Any]) -> None:
        for q in self._queues:
            _put(q, msg)

    @property
    def pages(self) -> int:
        return len(self._queues)


def _put(q: asyncio.Queue[dict[str, Any]], msg: dict[str, Any]) -> None:
    if q.full():
        q.get_nowait()
    q.put_nowait(msg)


class Dashboard:
    """The link, the telemetry and the pages, wired together."""

    def __init__(
        self,
        robot_host: str,
        robot_port: int,
        *,
        origin: tuple[float, float] | None = None,
        backoff: Backoff | None = None,
        ssl: SSLContext | None = None,
        server_hostname: str | None = None,
        planner: PlannerConfig | None = None,
    ) -> None:
        self.hub = Hub()
        self.telemetry = Telemetry(origin)
        self.fields = FieldView(planner)
        self.telemetry.on_pose = self._on_pose
        self.link = RobotLink(
            robot_host,
            robot_port,
            self.telemetry,
            self._publish,
            backoff=backoff,
            ssl=ssl,
            server_hostname=server_hostname,
        )

    def _publish(self, msg: dict[str, Any]) -> None:
        self.hub.publish(msg)
        if msg.get("type") == "frame":
            # The fence is drawn once the map has a frame to draw it in.
            self.hub.publish(self.fields.message(self.telemetry.frame))

    def _on_pose(self, x: float, y: float, segment: int | None) -> None:
        working = False
        if segment is not None:
            route = [self.telemetry.local(*p) for p in self.telemetry.route]
            kinds = self.fields.working_kinds(route)
            working = kinds is None or (0 <= segment < len(kinds) and kinds[segment] in WORKING)
        self.fields.pose(x, y, working)

    def snapshot(self) -> list[dict[str, Any]]:
        t = self.telemetry
        cover = self.fields.coverage_message(full=True)
        return [
            self.link.link_message(),
            t.frame_message(),
            t.route_message(),
            t.history_message(),
            t.live_message(time.time()),
            # Field work last: the earlier positions are what /api/state readers index.
            self.fields.message(t.frame),
            *([cover] if cover is not None else []),
        ]

    def set_geofence(self, fence: Geofence) -> None:
        self.fields.set_fence(fence.exterior, fence.holes, fence.source)

    def publish_coverage(self) -> None:
        msg = self.fields.coverage_message(full=False)
        if msg is not None:
            self.hub.publish(msg)

    async def command(self, name: str, msg: dict[str, Any]) -> dict[str, Any]:
        """A page command: the field work here, the rest through the robot link."""
        if name not in FIELD_COMMANDS:
            return await self.link.command(name, msg)
        reply: dict[str, Any] = {"type": "reply", "cmd": name, "ok": False}
        t, f = self.telemetry, self.fields
        try:
            if name == "load_field":
                origin = f.load_field(
                    str(msg.get("text", "")), str(msg.get("name", "field")), t.frame
                )
                if t.ensure_frame(*origin):
                    self._publish(t.frame_message())
                    self.hub.publish(t.route_message())
                text = f"{f.source}: {f.field.area / 1e4 if f.field else 0:.2f} ha"
                if msg.get("plan"):
                    plan = await asyncio.to_thread(f.plan_field, PlanForm.parse(msg["plan"]))
                    f.set_plan(plan)
                    text += f", {len(plan.rows)} rows planned"
            elif name == "plan":
                plan = await asyncio.to_thread(f.plan_field, PlanForm.parse(msg))
                f.set_plan(plan)
                s = f.summary or {}
                text = (
                    f"{s['rows']} rows at {s['angle_deg']:.1f}° ({s['pattern']}), "
                    f"{s['headland_passes']} headland passes, {s['waypoints']} waypoints, "
                    f"{s['distance_m']:.0f} m"
                )
            elif name == "load_route":
                points = f.load_route(
                    str(msg.get("text", "")), str(msg.get("name", "route")), t.frame
                )
                if t.ensure_frame(*points[0]):
                    self._publish(t.frame_message())
                text = f"{f.draft_source}: {len(points)} waypoints loaded (not sent yet)"
            else:  # send_route
                if len(f.draft) < 1:
                    raise PlanError("no route to send: plan the field or load a route file")
                points = [t.latlon(x, y) for x, y in f.draft]
                result = await self.link.replace_route(points, name)
                if result["ok"]:
                    f.sent()
                    self.hub.publish(f.message(t.frame))
                    cover = f.coverage_message(full=True)
                    if cover is not None:
                        self.hub.publish(cover)
                return result
        except (FieldError, PlanError, RouteFileError, ValueError) as e:
            reply["text"] = str(e)
            return reply
        self.hub.publish(f.message(t.frame))
        reply.update(ok=True, text=text)
        return reply


def same_origin(origin: str | None, host: str | None) -> bool:
    """True when a WebSocket's Origin is the page's own (http://HOST); browsers always send
    one, so a missing Origin is a non-browser client (tests, scripts) and allowed."""
    if origin is None:
        return True
    if host is None:
        return False
    return origin in (f"http://{host}", f"https://{host}")


def create_app(dashboard: Dashboard) -> Starlette:
    @asynccontextmanager
    async def lifespan(app: Starlette) -> AsyncIterator[None]:
        tasks = [
            asyncio.create_task(dashboard.link.run()),
            asyncio.create_task(_coverage_loop(dashboard)),
        ]
        try:
            yield
        finally:
            for task in tasks:
                task.cancel()
                with contextlib.suppress(asyncio.CancelledError):
                    await task

    async def index(request: Request) -> Response:
        return FileResponse(STATIC_DIR / "index.html", headers={"Cache-Control": "no-cache"})

    async def state(request: Request) -> Response:
        return JSONResponse(dashboard.snapshot())

    async def route_file(request: Request) -> Response:
        # The robot's route as it holds it, as the CSV `altar mcc route send` reads.
        return Response(
            route_csv(dashboard.telemetry.route),
            media_type="text/csv",
            headers={"Content-Disposition": 'attachment; filename="route.csv"'},
        )

    async def ws_endpoint(ws: WebSocket) -> None:
        # A WebSocket is not bound by the same-origin policy: without this check any page open
        # in the operator's browser could connect to the dashboard and drive the robot.
        if not same_origin(ws.headers.get("origin"), ws.headers.get("host")):
            await ws.close(code=1008)
            return
        await ws.accept()
        q = dashboard.hub.join()
        sender = asyncio.create_task(_send_loop(ws, q, dashboard))
        commands: set[asyncio.Task[None]] = set()
        try:
            while True:
                text = await ws.receive_text()
                task = asyncio.create_task(_run_command(dashboard, q, text))
                commands.add(task)
                task.add_done_callback(commands.discard)
        except WebSocketDisconnect:
            pass
        finally:
            dashboard.hub.leave(q)
            sender.cancel()
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await sender

    return Starlette(
        routes=[
            Route("/", index),
            Route("/api/state", state),
            Route("/api/route.csv", route_file),
            WebSocketRoute("/ws", ws_endpoint),
            Mount("/static", StaticFiles(directory=STATIC_DIR), name="static"),
        ],
        lifespan=lifespan,
    )


async def _run_command(dashboard: Dashboard, q: asyncio.Queue[dict[str, Any]], text: str) -> None:
    try:
        msg = json.loads(text)
        if not isinstance(msg, dict) or msg.get("type") != "cmd":
            raise ValueError("not a command")
        name = str(msg.get("cmd"))
    except ValueError as e:
        _put(q, {"type": "reply", "id": None, "ok": False, "text": f"bad message: {e}"})
        return
    reply = await dashboard.command(name, msg)
    reply["id"] = msg.get("id")
    _put(q, reply)
    if not reply["ok"] and name != "drive":
        log.info("page command %s refused: %s", name, reply.get("text"))


async def _coverage_loop(dashboard: Dashboard) -> None:
    while True:
        await asyncio.sleep(COVERAGE_PERIOD_S)
        dashboard.publish_coverage()


async def _send_loop(ws: WebSocket, q: asyncio.Queue[dict[str, Any]], dashboard: Dashboard) -> None:
    # The only writer of this socket: the snapshot, then events as they come and the telemetry
    # when it changed.
    sent_version = dashboard.telemetry.version
    for snap in dashboard.snapshot():
        await _send(ws, snap)
    loop = asyncio.get_running_loop()
    next_tel = loop.time() + TELEMETRY_PERIOD_S
    while True:
        timeout = max(0.0, next_tel - loop.time())
        try:
            msg: dict[str, Any] | None = await asyncio.wait_for(q.get(), timeout)
        except TimeoutError:
            msg = None
        if msg is not None:
            await _send(ws, msg)
        now = loop.time()
        if now >= next_tel:
            next_tel = now + TELEMETRY_PERIOD_S
            t = dashboard.telemetry
            if t.version != sent_version:
                sent_version = t.version
                await _send(ws, t.live_message(time.time()))


async def _send(ws: WebSocket, msg: dict[str, Any]) -> None:
    try:
        text = json.dumps(msg, allow_nan=False)
    except ValueError:  # a NaN slipped through: the page's JSON.parse would choke on it
        log.warning("dropping a %s message with a non-finite value", msg.get("type"))
        return
    await ws.send_text(text)
