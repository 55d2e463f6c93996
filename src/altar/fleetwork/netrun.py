"""`altar fleet run`'s shell: one MccClient per robot, moving bytes for the sans-IO FleetMcc.

Per robot, one task reads its statuses (Pose, Guidance) and system errors into the machine and
one sends, in order, the commands the machine asks for (an Abort goes ahead of anything still
queued). The main loop ticks the machine at 10 Hz, prints progress and ends when it has ended
and the last commands went out. Ctrl-C is the operator's Abort.
"""

from __future__ import annotations

import asyncio
import contextlib
import signal
import ssl
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass

from altar.client import CommandRefused, ConnectionLost, MccClient
from altar.fleet.mcc import OP_ABORT, OP_ADD, OP_AUTO, FleetMcc, Send
from altar.protocol import GuidanceStatus, Mode, PoseStatus, SensorId

PROG = "altar fleet run"
#: The machine's rate (s).
TICK_S = 0.1
#: After the run ended, the last commands (Aborts) get this long to go out (s).
DRAIN_S = 5.0


class PreflightError(Exception):
    """A robot that cannot be driven (exit `code`; the message names it)."""

    def __init__(self, code: int, message: str) -> None:
        super().__init__(message)
        self.code = code


@dataclass(frozen=True, slots=True)
class RobotAddress:
    name: str
    host: str
    port: int


@dataclass(frozen=True, slots=True)
class NetOptions:
    timeout_s: float = 5.0
    status_hz: float = 5.0
    force: bool = False
    progress_every_s: float = 10.0
    ssl: ssl.SSLContext | None = None
    server_hostname: str | None = None


@dataclass(slots=True)
class RunFigures:
    code: int
    message: str
    #: Wall and process CPU seconds from the supervisor's start to the end.
    wall_s: float = 0.0
    cpu_s: float = 0.0


def _say(text: str) -> None:
    print(f"{PROG}: {text}", file=sys.stderr, flush=True)


async def _connect(r: RobotAddress, o: NetOptions) -> MccClient:
    try:
        return await MccClient.connect(
            r.host,
            r.port,
            timeout_s=o.timeout_s,
            # The link is held for the whole field: a keep-alive well inside any link timeout.
            keepalive_s=0.5,
            ssl=o.ssl,
            server_hostname=o.server_hostname if o.ssl is not None else None,
        )
    except TimeoutError:
        raise PreflightError(
            2,
            f"{r.name}: cannot connect to {r.host}:{r.port}: no connection within "
            f"{o.timeout_s:g} s",
        ) from None
    except OSError as e:
        why = str(e) or type(e).__name__
        raise PreflightError(2, f"{r.name}: cannot connect to {r.host}:{r.port}: {why}") from None


async def _prepare(name: str, c: MccClient, o: NetOptions) -> None:
    """Take control with an empty route, out of auto, and subscribe to Pose and Guidance."""
    try:
        if await c.get_mode() == Mode.AUTO:
            if not o.force:
                raise PreflightError(1, f"{name} is in auto; --force sets manual first")
            await c.set_mode(Mode.MANUAL)
        await c.clear_waypoints()
        await c.subscribe(SensorId.POSE, hz=o.status_hz)
        await c.subscribe(SensorId.GUIDANCE, hz=o.status_hz)
    except CommandRefused as e:
        raise PreflightError(1, f"{name}: {e}") from None
    except ConnectionLost as e:
        raise PreflightError(2, f"{name}: connection lost: {e}") from None


async def _read(name: str, c: MccClient, m: FleetMcc) -> None:
    async for item in c.statuses():
        s = item.status
        now = time.monotonic()
        if isinstance(s, PoseStatus):
            m.pose(name, now, s.lat_deg, s.lon_deg, s.speed_mps)
        elif isinstance(s, GuidanceStatus):
            m.guidance(name, now, s.mode, s.flags)
    m.link_lost(name, time.monotonic(), "the connection closed")


async def _send(name: str, c: MccClient, q: asyncio.Queue[Send], m: FleetMcc) -> None:
    while True:
        s = await q.get()
        try:
            if s.op == OP_ADD:
                await c.add_waypoint(s.lat_deg, s.lon_deg)
            elif s.op == OP_AUTO:
                await c.set_mode(Mode.AUTO)
                m.auto_accepted(name, time.monotonic())
            else:
                await c.abort()
        except CommandRefused as e:
            if s.op != OP_ABORT:
                m.refused(name, time.monotonic(), str(e))
        except ConnectionLost as e:
            m.link_lost(name, time.monotonic(), str(e))
        finally:
            q.task_done()


async def drive_fleet(
    robots: list[RobotAddress],
    make_machine: Callable[[list[str], float], FleetMcc],
    o: NetOptions,
    on_end: Callable[[FleetMcc, RunFigures], None] | None = None,
) -> int:
    """Connect, prepare and drive every robot until the machine ends; the exit code."""
    clients: dict[str, MccClient] = {}
    tasks: list[asyncio.Task[None]] = []
    try:
        got = await asyncio.gather(*(_connect(r, o) for r in robots), return_exceptions=True)
        for r, c in zip(robots, got, strict=True):
            if isinstance(c, MccClient):
                clients[r.name] = c
        for c in got:
            if isinstance(c, BaseException):
                raise c
        for r in robots:
            await _prepare(r.name, clients[r.name], o)
        return await _drive(robots, clients, make_machine, o, tasks, on_end)
    except PreflightError as e:
        _say(str(e))
        return e.code
    finally:
        for t in tasks:
            t.cancel()
        for t in tasks:
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await t
        for c in clients.values():
            await c.close()


async def _drive(
    robots: list[RobotAddress],
    clients: dict[str, MccClient],
    make_machine: Callable[[list[str], float], FleetMcc],
    o: NetOptions,
    tasks: list[asyncio.Task[None]],
    on_end: Callable[[FleetMcc, RunFigures], None] | None,
) -> int:
    names = [r.name for r in robots]
    t0, cpu0 = time.monotonic(), time.process_time()
    m = make_machine(names, t0)
    queues: dict[str, asyncio.Queue[Send]] = {n: asyncio.Queue() for n in names}

    def listener(name: str) -> Callable[[int], None]:
        return lambda code: m.system_error(name, time.monotonic(), code)

    for n in names:
        c = clients[n]
        c.set_system_error_listener(listener(n))
        tasks.append(asyncio.create_task(_read(n, c, m), name=f"read-{n}"))
        tasks.append(asyncio.create_task(_send(n, c, queues[n], m), name=f"send-{n}"))
    loop = asyncio.get_running_loop()
    with contextlib.suppress(NotImplementedError):
        loop.add_signal_handler(signal.SIGINT, lambda: m.operator_abort(time.monotonic()))
    try:
        started: float | None = None
        cpu_start = cpu0
        last_line = -1e9
        next_tick = time.monotonic()
        while True:
            now = time.monotonic()
            for s in m.tick(now):
                q = queues[s.robot]
                if s.op == OP_ABORT:
                    # Ahead of anything still queued: nothing more is to be granted.
                    while not q.empty():
                        q.get_nowait()
                        q.task_done()
                q.put_nowait(s)
            if started is None and m.supervisor is not None:
                started, cpu_start = now, time.process_time()
                _say(f"driving {len(names)} robots: {m.rows_total} rows")
            if now - last_line >= o.progress_every_s or m.ending is not None:
                _say(m.progress_line(now))
                last_line = now
            if m.ending is not None:
                with contextlib.suppress(TimeoutError):
                    await asyncio.wait_for(
                        asyncio.gather(*(q.join() for q in queues.values())), DRAIN_S
                    )
                end = m.ending
                _say(end.message)
                if on_end is not None:
                    t_start = started if started is not None else t0
                    figures = RunFigures(
                        end.code,
                        end.message,
                        time.monotonic() - t_start,
                        time.process_time() - cpu_start,
                    )
                    on_end(m, figures)
                return end.code
            # Behind (the supervisor was built in a tick): tick on from now, not in a burst.
            next_tick = max(next_tick + TICK_S, time.monotonic() - TICK_S)
            await asyncio.sleep(max(0.0, next_tick - time.monotonic()))
    finally:
        with contextlib.suppress(NotImplementedError):
            loop.remove_signal_handler(signal.SIGINT)


__all__ = ["NetOptions", "RobotAddress", "RunFigures", "drive_fleet"]
