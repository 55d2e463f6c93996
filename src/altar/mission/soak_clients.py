"""The soak's Mission Control: N MCC clients in a process of their own (`python -m` this module).

Every client subscribes to GPS, Pose, Guidance, Differential and Diagnostics at the given rate and
reads everything it is sent. Client 0 commands: it loops the route by Clear + resend and auto,
sets auto again after a failsafe stop (the robot resumes at its cursor), and counts both. The last
client (with more than one) disconnects and connects again every `--reconnect-s` wall seconds,
so connections come and go through the soak. On stdin's end (or SIGTERM) every client closes
and one JSON line of counts is printed.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import signal
import sys
from dataclasses import asdict, dataclass, field

from altar.client import CommandRefused, ConnectionLost, MccClient
from altar.protocol import GuidanceFlag, GuidanceStatus, SensorId
from altar.protocol.codes import NO_SEGMENT

SENSORS = (
    SensorId.GPS,
    SensorId.POSE,
    SensorId.GUIDANCE,
    SensorId.DIFFERENTIAL,
    SensorId.DIAGNOSTICS,
)


@dataclass(slots=True)
class Counts:
    statuses: int = 0
    system_errors: dict[str, int] = field(default_factory=dict)
    route_loops: int = 0
    resumed_after_stop: int = 0
    reconnects: int = 0
    lost: int = 0


async def _client(
    port: int, hz: float, counts: Counts, route: list[tuple[float, float]] | None
) -> None:
    def on_error(code: int) -> None:
        key = f"0x{code:02x}"
        counts.system_errors[key] = counts.system_errors.get(key, 0) + 1

    c = await MccClient.connect("127.0.0.1", port, on_system_error=on_error)
    try:
        for s in SENSORS:
            await c.subscribe(s, hz=hz)
        if route is None:
            async for _ in c.statuses():
                counts.statuses += 1
            return
        await _command(c, route, counts)
    finally:
        await c.close()


async def _upload(c: MccClient, route: list[tuple[float, float]]) -> None:
    await c.clear_waypoints()
    for lat, lon in route:
        await c.add_waypoint(lat, lon)
    await c.set_mode(1)


async def _command(c: MccClient, route: list[tuple[float, float]], counts: Counts) -> None:
    await _upload(c, route)
    # Statuses queued before a command took effect still show the old state: act on each
    # event once, until a status in auto shows it is over.
    acted = False
    async for item in c.statuses():
        counts.statuses += 1
        g = item.status
        if not isinstance(g, GuidanceStatus):
            continue
        finished = g.mode == 1 and g.segment_index == NO_SEGMENT
        stopped = g.mode == 2 and bool(g.flags & GuidanceFlag.SAFETY_STOP)
        if acted:
            acted = finished or (g.mode != 1)
            continue
        if finished:
            counts.route_loops += 1  # finished: the route again, Clear + resend
            await _upload(c, route)
            acted = True
        elif stopped:
            try:
                await c.set_mode(1)  # a fault stopped it: auto resumes at the cursor
            except CommandRefused:
                continue  # not yet (e.g. no RTK fixed): again at the next Guidance
            counts.resumed_after_stop += 1
            acted = True


async def _reconnecting(port: int, hz: float, counts: Counts, period_s: float) -> None:
    while True:
        task = asyncio.create_task(_client(port, hz, counts, None))
        await asyncio.sleep(period_s)
        task.cancel()
        with contextlib.suppress(asyncio.CancelledError, ConnectionLost):
            await task
        counts.reconnects += 1


async def run(port: int, clients: int, hz: float, reconnect_s: float, route_json: str) -> Counts:
    route = [(float(a), float(b)) for a, b in json.loads(route_json)]
    counts = Counts()
    loop = asyncio.get_running_loop()
    stop = asyncio.Event()
    loop.add_signal_handler(signal.SIGTERM, stop.set)
    reader = asyncio.StreamReader()
    await loop.connect_read_pipe(lambda: asyncio.StreamReaderProtocol(reader), sys.stdin)

    async def stdin_end() -> None:
        await reader.read()
        stop.set()

    tasks = [asyncio.create_task(_client(port, hz, counts, route))]
    for _ in range(1, clients - 1 if clients > 1 else clients):
        tasks.append(asyncio.create_task(_client(port, hz, counts, None)))
    if clients > 1:
        tasks.append(asyncio.create_task(_reconnecting(port, hz, counts, reconnect_s)))
    watcher = asyncio.create_task(stdin_end())
    waiter = asyncio.create_task(stop.wait())
    done, _ = await asyncio.wait({waiter, *tasks}, return_when=asyncio.FIRST_COMPLETED)
    for t in done:
        if t is not waiter and t.exception() is not None:
            counts.lost += 1
            print(f"soak client failed: {t.exception()!r}", file=sys.stderr)
    for t in [*tasks, watcher, waiter]:
        t.cancel()
    for t in tasks:
        with contextlib.suppress(asyncio.CancelledError, ConnectionLost, ConnectionError):
            await t
    return counts


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--port", type=int, required=True)
    p.add_argument("--clients", type=int, default=10)
    p.add_argument("--hz", type=float, default=20.0)
    p.add_argument("--reconnect-s", type=float, default=30.0)
    p.add_argument("--route", required=True, help="JSON [[lat, lon], ...]")
    a = p.parse_args()
    counts = asyncio.run(run(a.port, a.clients, a.hz, a.reconnect_s, a.route))
    print(json.dumps(asdict(counts)), flush=True)


if __name__ == "__main__":
    main()
