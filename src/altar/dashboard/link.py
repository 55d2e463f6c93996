"""The dashboard's MCC link: one protocol client that reconnects with backoff.

It fills a `Telemetry` from the robot's statuses, keeps the route in step with the robot's list
(after every route command, and by polling, since another MCC may edit it), and runs the page's
commands, answering each with a plain reply: accepted, or refused with the code and what it means.
Everything the pages must see is handed to `publish` as a JSON-ready dict.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import math
import ssl
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from altar.client import CommandRefused, ConnectionLost, MccClient
from altar.dashboard.telemetry import Telemetry
from altar.protocol import (
    MODES_BY_NAME,
    GuidanceFlag,
    GuidanceStatus,
    ResponseCode,
    SensorId,
    system_error_meaning,
)
from altar.protocol.route import merged_route

log = logging.getLogger("altar.dashboard")

#: Statuses the page shows, and their rates (Hz).
DEFAULT_RATES: dict[SensorId, float] = {
    SensorId.POSE: 10.0,
    SensorId.GUIDANCE: 10.0,
    SensorId.AIM: 10.0,
    SensorId.DIFFERENTIAL: 10.0,
    SensorId.GPS: 2.0,
    SensorId.BATTERY: 1.0,
    SensorId.DIAGNOSTICS: 1.0,
}

#: A command that gets no answer within this many seconds is reported as such to the page.
COMMAND_TIMEOUT_S = 3.0


@dataclass(frozen=True, slots=True)
class Backoff:
    """Reconnect delays: `initial_s`, times `factor` after each failed attempt, at most `max_s`."""

    initial_s: float = 0.25
    factor: float = 2.0
    max_s: float = 5.0

    def __post_init__(self) -> None:
        if not (0.0 < self.initial_s <= self.max_s and math.isfinite(self.max_s)):
            raise ValueError(
                f"Backoff needs 0 < initial_s <= max_s, got {self.initial_s!r}, {self.max_s!r}"
            )
        if not self.factor >= 1.0:
            raise ValueError(f"Backoff.factor must be >= 1, got {self.factor!r}")

    def delay_s(self, failures: int) -> float:
        """Delay before the next attempt after `failures` (≥ 1) failures in a row."""
        return min(self.max_s, self.initial_s * self.factor ** max(0, failures - 1))


def explain_refusal(command: str, code: int, guidance: GuidanceStatus | None) -> str:
    """What a refused command's error byte means here, from the latest Guidance flags.

    The flags tell whether this client holds control, whether a heading calibration exists,
    RTK fixed and safety stop; whether *another* MCC holds control cannot be seen, only guessed.
    """
    if code == ResponseCode.REFUSED:
        flags = None if guidance is None else guidance.flags
        causes: list[str] = []
        if command == "set_mode:auto":
            if flags is None or not flags & GuidanceFlag.HEADING_CALIBRATED:
                causes.append("no valid heading calibration (run calibrate first)")
            if flags is None or not flags & GuidanceFlag.RTK_FIXED:
                causes.append("the position is not RTK fixed (the robot may require it)")
        elif flags is None or flags & GuidanceFlag.SAFETY_STOP:
            causes.append("a safety stop is active (clear it by setting a mode)")
        if flags is None or not flags & GuidanceFlag.HOLDS_CONTROL:
            causes.append("another MCC may hold control")
        if not causes:
            causes.append("the robot's state does not allow it now")
        return "refused now: " + "; or ".join(causes)
    if code == ResponseCode.OUT_OF_RANGE:
        if command.startswith("add_waypoint"):
            return "out of range: the point is too far from the mission origin or outside the fence"
        if command == "drive":
            return "out of range: speed above the robot's limits"
        return "out of range"
    if code == ResponseCode.LIST_FULL:
        return "the waypoint list is full"
    if code == ResponseCode.MALFORMED:
        return "malformed: a value is NaN or infinite"
    if code == ResponseCode.NOT_SUPPORTED:
        return "not supported by this robot"
    return f"refused with code 0x{code:02X}"


class RobotLink:
    """Owns the MCC connection to `host:port`; `run()` until cancelled."""

    def __init__(
        self,
        host: str,
        port: int,
        telemetry: Telemetry,
        publish: Callable[[dict[str, Any]], None],
        *,
        backoff: Backoff | None = None,
        connect_timeout_s: float = 2.0,
        route_poll_s: float = 2.0,
        rates: dict[SensorId, float] | None = None,
        wall: Callable[[], float] = time.time,
        ssl: ssl.SSLContext | None = None,
        server_hostname: str | None = None,
    ) -> None:
        self.host, self.port = host, port
        self.ssl, self.server_hostname = ssl, server_hostname  # mutual TLS (altar.tls)
        self.telemetry = telemetry
        self._publish = publish
        self.backoff = backoff or Backoff()
        self.connect_timeout_s = connect_timeout_s
        self.route_poll_s = route_poll_s
        self.rates = dict(DEFAULT_RATES if rates is None else rates)
        self._wall = wall
        self.client: MccClient | None = None
        self.state = "connecting"
        self.reason = ""
        self.retry_at: float | None = None
        self.failures = 0
        self.connects = 0
        self._frame_published = telemetry.frame is not None

    # ---------------------------------------------------------------- state for the page
    @property
    def robot(self) -> str:
        return f"{self.host}:{self.port}"

    def link_message(self) -> dict[str, Any]:
        retry_in = None if self.retry_at is None else max(0.0, self.retry_at - self._wall())
        return {
            "type": "link",
            "state": self.state,
            "robot": self.robot,
            "reason": self.reason,
            "retry_in_s": None if retry_in is None else round(retry_in, 2),
            "failures": self.failures,
            "connects": self.connects,
        }

    def _set_state(self, state: str, reason: str = "", retry_in_s: float | None = None) -> None:
        self.state, self.reason = state, reason
        self.retry_at = None if retry_in_s is None else self._wall() + retry_in_s
        self._publish(self.link_message())

    # ---------------------------------------------------------------- the connection loop
    async def run(self) -> None:
        while True:
            self._set_state("connecting", self.reason)
            try:
                client = await MccClient.connect(
                    self.host,
                    self.port,
                    timeout_s=self.connect_timeout_s,
                    ssl=self.ssl,
                    server_hostname=self.server_hostname,
                )
            except (OSError, TimeoutError) as e:
                self.failures += 1
                delay = self.backoff.delay_s(self.failures)
                why = str(e) or type(e).__name__
                self._set_state("lost", f"cannot connect to {self.robot}: {why}", delay)
                await asyncio.sleep(delay)
                continue
            self.failures = 0
            self.connects += 1
            self.client = client
            try:
                reason = await self._session(client)
            finally:
                self.client = None
                await client.close()
            self.failures = 1
            delay = self.backoff.delay_s(self.failures)
            log.warning("link to %s lost: %s", self.robot, reason)
            self._set_state("lost", reason, delay)
            await asyncio.sleep(delay)

    async def _session(self, client: MccClient) -> str:
        """Serve one connection; returns why it ended."""
        try:
            # The route first, so that its first waypoint can fix the map frame before any pose.
            await self._refresh_route(client)
            for sensor, hz in self.rates.items():
                try:
                    await client.subscribe(sensor, hz=hz)
                except CommandRefused as e:
                    self._notice("warning", f"the robot does not send {sensor.name}: {e.meaning}")
        except ConnectionLost as e:
            return str(e)
        self._set_state("connected")
        tasks = [
            asyncio.create_task(self._consume_statuses(client)),
            asyncio.create_task(self._consume_errors(client)),
            asyncio.create_task(self._poll_route(client)),
        ]
        try:
            done, _ = await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
            for task in done:
                exc = task.exception()
                if isinstance(exc, ConnectionLost):
                    return str(exc)
                if exc is not None:
                    log.error("dashboard link task failed", exc_info=exc)
                    return f"dashboard error: {exc!r}"
            return "the robot closed the connection"
        finally:
            for task in tasks:
                task.cancel()
                with contextlib.suppress(asyncio.CancelledError, Exception):
                    await task

    async def _consume_statuses(self, client: MccClient) -> None:
        async for item in client.statuses():
            self.telemetry.apply(item.status, item.t_unix_s)
            if not self._frame_published and self.telemetry.frame is not None:
                self._frame_published = True
                self._publish(self.telemetry.frame_message())
                self._publish(self.telemetry.route_message())

    async def _consume_errors(self, client: MccClient) -> None:
        async for code in client.system_errors():
            self._publish(
                {
                    "type": "system_error",
                    "code": code,
                    "meaning": system_error_meaning(code),
                    "t": round(self._wall(), 3),
                }
            )

    async def _poll_route(self, client: MccClient) -> None:
        while True:
            await asyncio.sleep(self.route_poll_s)
            await self._refresh_route(client)

    async def _refresh_route(self, client: MccClient) -> None:
        route = await asyncio.wait_for(client.get_waypoints(), COMMAND_TIMEOUT_S)
        had_frame = self.telemetry.frame is not None
        if self.telemetry.set_route(route.points):
            if not had_frame and self.telemetry.frame is not None:
                self._frame_published = True
                self._publish(self.telemetry.frame_message())
            self._publish(self.telemetry.route_message())

    def _notice(self, level: str, text: str) -> None:
        self._publish({"type": "notice", "level": level, "text": text})

    # ---------------------------------------------------------------- the page's commands
    async def command(self, name: str, args: dict[str, Any]) -> dict[str, Any]:
        """Run one page command; the reply says plainly whether the robot accepted it."""
        reply: dict[str, Any] = {"type": "reply", "cmd": name, "ok": False}
        client = self.client
        if client is None or client.closed:
            reply["text"] = f"no link to the robot ({self.robot}): {self.reason or self.state}"
            return reply
        key = name
        try:
            if name == "abort":
                await asyncio.wait_for(client.abort(), COMMAND_TIMEOUT_S)
            elif name == "set_mode":
                mode = MODES_BY_NAME.get(str(args.get("mode")))
                if mode is None:
                    raise ValueError(f"mode {args.get('mode')!r} is not auto, manual or calibrate")
                key = f"set_mode:{mode.name.lower()}"
                await asyncio.wait_for(client.set_mode(mode), COMMAND_TIMEOUT_S)
            elif name == "drive":
                v, w = _finite(args, "v"), _finite(args, "w")
                await asyncio.wait_for(client.drive(v, w), COMMAND_TIMEOUT_S)
            elif name == "add_waypoint":
                lat, lon = self.telemetry.latlon(_finite(args, "x"), _finite(args, "y"))
                await asyncio.wait_for(client.add_waypoint(lat, lon), COMMAND_TIMEOUT_S)
            elif name == "add_waypoint_here":
                pose = self.telemetry.pose
                if pose is None:
                    raise ValueError("no pose received yet")
                await asyncio.wait_for(
                    client.add_waypoint(pose.lat_deg, pose.lon_deg), COMMAND_TIMEOUT_S
                )
            elif name == "clear_waypoints":
                await asyncio.wait_for(client.clear_waypoints(), COMMAND_TIMEOUT_S)
            elif name in ("move_waypoint", "delete_waypoint"):
                return await self.replace_route(self._edited_route(name, args), name)
            else:
                raise ValueError(f"unknown command {name!r}")
        except CommandRefused as e:
            text = explain_refusal(key, e.code, self.telemetry.guidance)
            reply.update(code=e.code, meaning=e.meaning, text=text)
            return reply
        except ConnectionLost as e:
            reply["text"] = f"link lost before the robot answered: {e}"
            return reply
        except TimeoutError:
            reply["text"] = f"the robot did not answer within {COMMAND_TIMEOUT_S:g} s"
            return reply
        except ValueError as e:
            reply["text"] = str(e)
            return reply
        if name in ("add_waypoint", "add_waypoint_here", "clear_waypoints"):
            with contextlib.suppress(ConnectionLost, CommandRefused, TimeoutError):
                await self._refresh_route(client)
        reply.update(ok=True, text="accepted")
        if name == "set_mode":
            reply["mode"] = int(MODES_BY_NAME[str(args["mode"])])
        return reply

    def _edited_route(self, name: str, args: dict[str, Any]) -> list[tuple[float, float]]:
        """The robot's route with one waypoint moved to (x, y) map metres, or deleted."""
        route = list(self.telemetry.route)
        index = args.get("index")
        if isinstance(index, bool) or not isinstance(index, int) or not 0 <= index < len(route):
            raise ValueError(f"waypoint index {index!r} is not in the route (0..{len(route) - 1})")
        if name == "delete_waypoint":
            del route[index]
        else:
            route[index] = self.telemetry.latlon(_finite(args, "x"), _finite(args, "y"))
        return route

    def driving_refusal(self) -> str | None:
        """Why the route may not be replaced now (the robot drives it in auto), or None."""
        g = self.telemetry.guidance
        if (
            g is not None
            and g.mode == MODES_BY_NAME["auto"]
            and g.flags & GuidanceFlag.ROUTE_ACTIVE
        ):
            return (
                "the robot is driving this route in auto: editing it means clearing and "
                "resending it, which would stop the vehicle — Abort (or set manual) first"
            )
        return None

    async def replace_route(self, points: list[tuple[float, float]], name: str) -> dict[str, Any]:
        """Clear the robot's list, add `points` (lat, lon) one by one and read them back: all or
        nothing (on a refusal the list is cleared again and the reply names the waypoint)."""
        reply: dict[str, Any] = {"type": "reply", "cmd": name, "ok": False}
        client = self.client
        if client is None or client.closed:
            reply["text"] = f"no link to the robot ({self.robot}): {self.reason or self.state}"
            return reply
        why = self.driving_refusal()
        if why is not None:
            reply.update(text=why, refused=True)
            return reply
        try:
            await asyncio.wait_for(client.clear_waypoints(), COMMAND_TIMEOUT_S)
            for i, (lat, lon) in enumerate(points, 1):
                try:
                    await asyncio.wait_for(client.add_waypoint(lat, lon), COMMAND_TIMEOUT_S)
                except CommandRefused as e:
                    with contextlib.suppress(CommandRefused):
                        await asyncio.wait_for(client.clear_waypoints(), COMMAND_TIMEOUT_S)
                    text = explain_refusal("add_waypoint", e.code, self.telemetry.guidance)
                    reply.update(
                        code=e.code,
                        meaning=e.meaning,
                        text=f"waypoint {i} of {len(points)}: {text}; the robot's list was cleared",
                    )
                    return reply
            got = await asyncio.wait_for(client.get_waypoints(), COMMAND_TIMEOUT_S)
            expected = tuple(merged_route(points))
            if got.points != expected:
                with contextlib.suppress(CommandRefused):
                    await asyncio.wait_for(client.clear_waypoints(), COMMAND_TIMEOUT_S)
                reply["text"] = (
                    f"read-back differs (robot holds {len(got.points)}, expected "
                    f"{len(expected)}); the robot's list was cleared"
                )
                return reply
            await self._refresh_route(client)
        except CommandRefused as e:
            reply.update(code=e.code, meaning=e.meaning, text=explain_refusal(name, e.code, None))
            return reply
        except ConnectionLost as e:
            reply["text"] = f"link lost before the robot answered: {e}"
            return reply
        except TimeoutError:
            reply["text"] = f"the robot did not answer within {COMMAND_TIMEOUT_S:g} s"
            return reply
        reply.update(ok=True, text=f"accepted: {len(expected)} waypoints on the robot")
        return reply


def _finite(args: dict[str, Any], name: str) -> float:
    value = args.get(name)
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"{name} = {value!r} is not a number")
    if not math.isfinite(value):
        raise ValueError(f"{name} = {value!r} is not finite")
    return float(value)
