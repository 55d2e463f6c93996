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

from altar.dashboard.link import Backoff, RobotLink
from altar.dashboard.telemetry import Telemetry

log = logging.getLogger("altar.dashboard")

STATIC_DIR = Path(__file__).with_name("static")
#: Live telemetry to each page at most this often (s).
TELEMETRY_PERIOD_S = 0.1
#: Events queued for one page before the oldest are dropped (a page that stopped reading).
CLIENT_QUEUE = 2000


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
    ) -> None:
        self.hub = Hub()
        self.telemetry = Telemetry(origin)
        self.link = RobotLink(
            robot_host,
            robot_port,
            self.telemetry,
            self.hub.publish,
            backoff=backoff,
            ssl=ssl,
            server_hostname=server_hostname,
        )

    def snapshot(self) -> list[dict[str, Any]]:
        t = self.telemetry
        return [
            self.link.link_message(),
            t.frame_message(),
            t.route_message(),
            t.history_message(),
            t.live_message(time.time()),
        ]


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
        task = asyncio.create_task(dashboard.link.run())
        try:
            yield
        finally:
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await task

    async def index(request: Request) -> Response:
        return FileResponse(STATIC_DIR / "index.html", headers={"Cache-Control": "no-cache"})

    async def state(request: Request) -> Response:
        return JSONResponse(dashboard.snapshot())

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
    reply = await dashboard.link.command(name, msg)
    reply["id"] = msg.get("id")
    _put(q, reply)
    if not reply["ok"] and name != "drive":
        log.info("page command %s refused: %s", name, reply.get("text"))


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
