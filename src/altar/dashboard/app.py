"""The dashboard's ASGI app: one page, its static files, and a WebSocket for live data.

The page is served at once, whatever the links to the robots are doing. Each WebSocket gets, on
connecting, per robot the link state, the route and the history (trail, cross-track plot), the
one map frame, the field work, each robot's coverage and the robot list; then events as they
happen, and each robot's live telemetry and the list at most 10 times a second. Every robot's
message carries `robot_id`. The page's commands come back over the same socket as
`{"type": "cmd", "id": N, "cmd": NAME, "robot_id"?: ROBOT, ...args}` and are each answered
`{"type": "reply", "id": N, "ok": ..., "text": ...}`; `fleet_abort` sends Abort to every robot.
"""

from __future__ import annotations

import asyncio
import contextlib
import functools
import json
import logging
import time
from collections.abc import AsyncIterator, Sequence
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
from altar.dashboard.fleetview import (
    ErrorTally,
    FleetCoverage,
    RobotSpec,
    check_fleet,
    fleet_abort_reply,
    resolve_target,
    robot_colour,
    robot_row,
    robots_message,
)
from altar.dashboard.link import Backoff, RobotLink
from altar.dashboard.telemetry import MapFrame, Telemetry
from altar.field.plan import FieldPlan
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
#: Of those, the ones for no robot (send_route goes to the robot the page names).
ROBOTLESS_COMMANDS = FIELD_COMMANDS - {"send_route"}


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


class RobotUnit:
    """One robot of the dashboard: its name and address, colour, telemetry, link and errors."""

    def __init__(self, spec: RobotSpec, colour: str, telemetry: Telemetry) -> None:
        self.spec, self.colour, self.telemetry = spec, colour, telemetry
        self.errors = ErrorTally()
        self.link: RobotLink  # set by the Dashboard, which owns the publish callback

    @property
    def name(self) -> str:
        return self.spec.name

    def tag(self, msg: dict[str, Any]) -> dict[str, Any]:
        return {**msg, "robot_id": self.spec.name}


class Dashboard:
    """The robots' links and telemetry, the field work and the pages, wired together.

    `Dashboard(host, port)` is one robot; `Dashboard(robots=[RobotSpec…])` a fleet, one link
    per robot, all drawn in one map frame."""

    def __init__(
        self,
        robot_host: str | None = None,
        robot_port: int | None = None,
        *,
        robots: Sequence[RobotSpec] | None = None,
        origin: tuple[float, float] | None = None,
        backoff: Backoff | None = None,
        ssl: SSLContext | None = None,
        server_hostname: str | None = None,
        planner: PlannerConfig | None = None,
    ) -> None:
        if robots is None:
            if robot_host is None or robot_port is None:
                raise ValueError("Dashboard needs robot_host and robot_port, or robots")
            robots = [RobotSpec(f"{robot_host}:{robot_port}", robot_host, robot_port)]
        check_fleet(robots)
        self.hub = Hub()
        self.map = MapFrame(origin)
        self.fields = FieldView(planner)
        self.units: dict[str, RobotUnit] = {}
        for i, spec in enumerate(robots):
            unit = RobotUnit(spec, robot_colour(i), Telemetry(map_frame=self.map))
            unit.telemetry.on_pose = functools.partial(self._on_pose, spec.name)
            unit.link = RobotLink(
                spec.host,
                spec.port,
                unit.telemetry,
                functools.partial(self._publish, unit),
                backoff=backoff,
                ssl=ssl,
                server_hostname=server_hostname,
            )
            self.units[spec.name] = unit
        self.names = tuple(self.units)
        self.coverage = FleetCoverage(self.names, [u.colour for u in self.units.values()])

    # The first robot's, for the single-robot callers; the frame is every robot's.
    @property
    def telemetry(self) -> Telemetry:
        return self.units[self.names[0]].telemetry

    @property
    def link(self) -> RobotLink:
        return self.units[self.names[0]].link

    def _publish(self, unit: RobotUnit, msg: dict[str, Any]) -> None:
        kind = msg.get("type")
        if kind == "frame":  # one map frame for all robots: not a robot's message
            self.hub.publish(msg)
            # The fence is drawn once the map has a frame to draw it in.
            self.hub.publish(self.fields.message(self.map.frame))
            return
        if kind == "route":
            t = unit.telemetry
            self.coverage.set_route(unit.name, [t.local(*p) for p in t.route])
        elif kind == "system_error":
            unit.errors.add(int(msg["code"]), str(msg["meaning"]), float(msg["t"]))
        self.hub.publish(unit.tag(msg))

    def _on_pose(self, name: str, x: float, y: float, segment: int | None) -> None:
        self.coverage.pose(name, x, y, segment)

    def robots_message(self, now_unix_s: float) -> dict[str, Any]:
        """The robot list: one row per robot, in the order given."""
        return robots_message(
            robot_row(
                u.spec,
                u.colour,
                u.link.link_message(),
                u.telemetry.live_message(now_unix_s),
                u.errors,
                len(u.telemetry.route),
                self.coverage.covered_m2(u.name),
            )
            for u in self.units.values()
        )

    def snapshot(self) -> list[dict[str, Any]]:
        now = time.time()
        units = list(self.units.values())
        out: list[dict[str, Any]] = []
        for i, u in enumerate(units):
            t = u.telemetry
            out.append(u.tag(u.link.link_message()))
            if i == 0:
                out.append(t.frame_message())
            out += [u.tag(m) for m in (t.route_message(), t.history_message())]
            out.append(u.tag(t.live_message(now)))
        # Field work last: the earlier positions are what /api/state readers index (the first
        # robot's link, frame, route, history, telemetry).
        out.append(self.fields.message(self.map.frame))
        out += self.coverage.messages(full=True)
        out.append(self.robots_message(now))
        return out

    def set_geofence(self, fence: Geofence) -> None:
        self.fields.set_fence(fence.exterior, fence.holes, fence.source)

    def set_plan(self, plan: FieldPlan) -> None:
        """A plan for the loaded field: the draft, and every robot's coverage at its width."""
        self.fields.set_plan(plan)
        self.coverage.set_plan(plan, self.fields.field)

    def publish_coverage(self) -> None:
        for msg in self.coverage.messages(full=False):
            self.hub.publish(msg)

    def _publish_coverage_full(self) -> None:
        for msg in self.coverage.messages(full=True):
            self.hub.publish(msg)

    async def command(self, name: str, msg: dict[str, Any]) -> dict[str, Any]:
        """A page command: the fleet Abort, the field work here, the rest to one robot."""
        if name == "fleet_abort":
            units = list(self.units.values())
            replies = await asyncio.gather(*(u.link.command("abort", {}) for u in units))
            return fleet_abort_reply([(u.name, r) for u, r in zip(units, replies, strict=True)])
        reply: dict[str, Any] = {"type": "reply", "cmd": name, "ok": False}
        unit = None
        if name not in ROBOTLESS_COMMANDS:
            try:
                unit = self.units[resolve_target(msg, self.names)]
            except ValueError as e:
                reply["text"] = str(e)
                return reply
            if name not in FIELD_COMMANDS:
                return unit.tag(await unit.link.command(name, msg))
        t, f = self.telemetry, self.fields
        try:
            if name == "load_field":
                origin = f.load_field(
                    str(msg.get("text", "")), str(msg.get("name", "field")), t.frame
                )
                self.coverage.set_plan(None, None)
                if t.ensure_frame(*origin):
                    self.hub.publish(t.frame_message())
                    for u in self.units.values():
                        self.hub.publish(u.tag(u.telemetry.route_message()))
                text = f"{f.source}: {f.field.area / 1e4 if f.field else 0:.2f} ha"
                if msg.get("plan"):
                    plan = await asyncio.to_thread(f.plan_field, PlanForm.parse(msg["plan"]))
                    self.set_plan(plan)
                    text += f", {len(plan.rows)} rows planned"
                self._publish_coverage_full()
            elif name == "plan":
                plan = await asyncio.to_thread(f.plan_field, PlanForm.parse(msg))
                self.set_plan(plan)
                self._publish_coverage_full()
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
                    self.hub.publish(t.frame_message())
                    self.hub.publish(f.message(t.frame))
                text = f"{f.draft_source}: {len(points)} waypoints loaded (not sent yet)"
            else:  # send_route, to one robot
                assert unit is not None
                if len(f.draft) < 1:
                    raise PlanError("no route to send: plan the field or load a route file")
                points = [t.latlon(x, y) for x, y in f.draft]
                result = unit.tag(await unit.link.replace_route(points, name))
                if result["ok"]:
                    if f.sent():
                        self.coverage.reset(unit.name)
                    self.hub.publish(f.message(t.frame))
                    self._publish_coverage_full()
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
        tasks = [asyncio.create_task(u.link.run()) for u in dashboard.units.values()]
        tasks.append(asyncio.create_task(_coverage_loop(dashboard)))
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
        # A robot's route as it holds it (?robot=NAME, default the first), as the CSV
        # `altar mcc route send` reads.
        name = request.query_params.get("robot", dashboard.names[0])
        unit = dashboard.units.get(name)
        if unit is None:
            return Response(f"no robot {name!r} here\n", status_code=404, media_type="text/plain")
        return Response(
            route_csv(unit.telemetry.route),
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
        who = f" for {reply['robot_id']}" if "robot_id" in reply else ""
        log.info("page command %s%s refused: %s", name, who, reply.get("text"))


async def _coverage_loop(dashboard: Dashboard) -> None:
    while True:
        await asyncio.sleep(COVERAGE_PERIOD_S)
        dashboard.publish_coverage()


async def _send_loop(ws: WebSocket, q: asyncio.Queue[dict[str, Any]], dashboard: Dashboard) -> None:
    # The only writer of this socket: the snapshot, then events as they come, and each robot's
    # telemetry and the robot list when they changed.
    units = list(dashboard.units.values())
    sent_versions = [u.telemetry.version for u in units]
    snapshot = dashboard.snapshot()
    for snap in snapshot:
        await _send(ws, snap)
    sent_rows = snapshot[-1]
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
            wall = time.time()
            for i, u in enumerate(units):
                if u.telemetry.version != sent_versions[i]:
                    sent_versions[i] = u.telemetry.version
                    await _send(ws, u.tag(u.telemetry.live_message(wall)))
            rows = dashboard.robots_message(wall)
            if rows != sent_rows:
                sent_rows = rows
                await _send(ws, rows)


async def _send(ws: WebSocket, msg: dict[str, Any]) -> None:
    try:
        text = json.dumps(msg, allow_nan=False)
    except ValueError:  # a NaN slipped through: the page's JSON.parse would choke on it
        log.warning("dropping a %s message with a non-finite value", msg.get("type"))
        return
    await ws.send_text(text)
