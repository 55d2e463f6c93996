"""The server over 127.0.0.1: error codes and their order, control, framing, bad clients."""

from __future__ import annotations

import asyncio
import math
import socket
import time
from collections.abc import Awaitable, Callable
from typing import Any

from altar.client import CommandRefused, MccClient
from altar.fake_robot import FakeRobot, FakeRobotParams
from altar.geo import LocalFrame
from altar.protocol import (
    Abort,
    AddWaypoint,
    Cancel,
    ClearWaypoints,
    GetMode,
    GetModeResponse,
    GetWaypoints,
    GetWaypointsResponse,
    GuidanceStatus,
    Mode,
    PoseStatus,
    RobotPacketDecoder,
    SensorId,
    SetDifferential,
    SetMode,
    Status,
    Subscribe,
    SystemErrorCode,
    SystemErrorPacket,
    encode,
)
from altar.server import MccServer

LAT0, LON0 = 57.0147, 9.9860
FRAME = LocalFrame.at(LAT0, LON0)
TIMEOUT = 5.0


def run(
    test: Callable[[MccServer, FakeRobot], Awaitable[None]],
    params: FakeRobotParams | None = None,
    scale: float = 1.0,
    **server_kw: Any,
) -> None:
    async def main() -> None:
        t0 = time.monotonic()

        def clock() -> float:  # the robot clock, `scale` times faster than the wall
            return (time.monotonic() - t0) * scale

        robot = FakeRobot(params or FakeRobotParams(), clock=clock)
        server = MccServer(robot, "127.0.0.1", 0, clock=clock, time_scale=scale, **server_kw)
        async with server:
            await asyncio.wait_for(test(server, robot), 20.0)

    asyncio.run(main())


class Raw:
    """A bare TCP peer: writes bytes, reads decoded robot packets."""

    def __init__(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        self.reader, self.writer = reader, writer
        self.decoder = RobotPacketDecoder()
        self.statuses: list[Status] = []

    @classmethod
    async def open(cls, port: int) -> Raw:
        r, w = await asyncio.open_connection("127.0.0.1", port)
        return cls(r, w)

    def send(self, *packets: Any) -> None:
        self.writer.write(b"".join(encode(p) for p in packets))

    async def replies(self, n: int) -> list[Any]:
        """The next n non-status packets (statuses are kept aside)."""
        out: list[Any] = []
        while len(out) < n:
            while (p := self.decoder.next_packet()) is not None:
                if isinstance(p, Status):
                    self.statuses.append(p)
                else:
                    out.append(p)
            if len(out) >= n:
                break
            data = await asyncio.wait_for(self.reader.read(65536), TIMEOUT)
            assert data, f"connection closed after {out}"
            self.decoder.feed(data)
        return out

    async def codes(self, *packets: Any) -> list[int]:
        self.send(*packets)
        return [r.error for r in await self.replies(len(packets))]

    async def closed(self) -> bool:
        """Read to the end: True once the peer closed (bounded by TIMEOUT)."""
        while True:
            data = await asyncio.wait_for(self.reader.read(65536), TIMEOUT)
            if not data:
                return True
            self.decoder.feed(data)

    def close(self) -> None:
        self.writer.close()


def far_point(metres: float) -> tuple[float, float]:
    return FRAME.to_latlon(metres, 0.0)


# ----------------------------------------------------------------- error codes and their order


def test_every_error_code() -> None:
    async def t(server: MccServer, robot: FakeRobot) -> None:
        a = await Raw.open(server.port)
        nan = math.nan
        assert await a.codes(
            SetDifferential(1, nan, 0.0),
            SetDifferential(2, 0.0, math.inf),
            AddWaypoint(3, nan, LON0),
        ) == [1, 1, 1]
        assert await a.codes(Subscribe(4, 0x99, 10), Cancel(5, 0x01)) == [2, 2]
        assert (
            await a.codes(
                Subscribe(6, 0x10, 0),
                Subscribe(7, 0x10, 6668),
                SetMode(8, 0),
                SetMode(9, 4),
                AddWaypoint(10, 84.5, LON0),
                AddWaypoint(11, LAT0, 180.5),
                SetDifferential(12, 2.6, 0.0),
                SetDifferential(13, 0.0, -3.6),
            )
            == [3] * 8
        )
        assert await a.codes(Subscribe(14, 0x02, 10), Subscribe(15, 0x03, 10)) == [4, 4]
        assert await a.codes(Cancel(16, 0x02)) == [4]
        # Accepted edge values.
        assert await a.codes(
            Subscribe(17, 0x10, 6667),
            Subscribe(18, 0x10, 1),
            SetDifferential(19, 2.59, -3.51),
            Cancel(20, 0x11),  # not subscribed: accepted
        ) == [0, 0, 0, 0]
        # Mission checks of the robot: 2 km from the origin (the first waypoint), list full.
        assert await a.codes(AddWaypoint(21, LAT0, LON0), AddWaypoint(22, *far_point(2100))) == [
            0,
            3,
        ]
        assert await a.codes(AddWaypoint(23, *far_point(10)), AddWaypoint(24, *far_point(20))) == [
            0,
            6,
        ]
        # Safety stop: motion refused until Set mode clears it.
        robot.trigger_safety_stop(SystemErrorCode.VEHICLE_STUCK)
        errs = await a.replies(2)
        assert errs == [SystemErrorPacket(0x02), SystemErrorPacket(0x08)]
        assert await a.codes(SetDifferential(25, 0.5, 0.0)) == [5]
        assert await a.codes(SetMode(26, 2), SetDifferential(27, 0.5, 0.0)) == [0, 0]
        a.close()

    run(t, FakeRobotParams(capacity=2))


def test_auto_refused_without_calibration_then_allowed_after_mode_3() -> None:
    async def t(server: MccServer, robot: FakeRobot) -> None:
        a = await Raw.open(server.port)
        assert await a.codes(SetMode(1, 1)) == [5]
        assert not robot.calibrated
        robot._calib_s = 10.0  # as if 60 headings above 2 m/s had been collected
        assert await a.codes(SetMode(2, 3)) == [0]
        assert robot.calibrated is False  # a fresh run starts over
        a.close()

    run(t, FakeRobotParams(calibrated=False))


def test_check_order() -> None:
    """0x01, then control 0x05, then 0x02/0x04/0x03, then the robot's state checks."""

    async def t(server: MccServer, robot: FakeRobot) -> None:
        a, b = await Raw.open(server.port), await Raw.open(server.port)
        assert await a.codes(ClearWaypoints(1)) == [0]  # a takes control
        assert await b.codes(SetDifferential(1, math.nan, 9.0)) == [1]  # NaN before control
        assert await b.codes(SetDifferential(2, 9.0, 0.0), SetMode(3, 9)) == [5, 5]
        assert await b.codes(AddWaypoint(4, 95.0, 0.0)) == [5]  # control before range
        assert await a.codes(Subscribe(5, 0x99, 0), Subscribe(6, 0x02, 0)) == [2, 4]
        a.close()
        b.close()

    run(t)


# ----------------------------------------------------------------- control rule


def test_control_rule() -> None:
    async def t(server: MccServer, robot: FakeRobot) -> None:
        a, b = await Raw.open(server.port), await Raw.open(server.port)
        # A rejected command does not take control.
        assert await b.codes(SetMode(1, 7)) == [3]
        assert await a.codes(AddWaypoint(1, LAT0, LON0)) == [0]  # a holds control now
        assert await b.codes(
            SetMode(2, 2),
            SetDifferential(3, 0.1, 0.0),
            AddWaypoint(4, LAT0, LON0),
            ClearWaypoints(5),
        ) == [5, 5, 5, 5]
        # Gets, subscriptions and Abort are open to everyone.
        b.send(GetMode(6), GetWaypoints(7, 0, 0), Subscribe(8, 0x10, 100), Abort(9))
        replies = await b.replies(4)
        assert [r.error for r in replies] == [0, 0, 0, 0]
        assert isinstance(replies[1], GetWaypointsResponse) and len(replies[1].waypoints) == 1
        assert await a.codes(SetMode(10, 1)) == [0]
        assert await b.codes(Abort(11)) == [0]
        assert robot.mode() == Mode.MANUAL and len(robot.waypoints()) == 1  # list kept
        # The holder leaves: control is released, the next commanding client takes it.
        a.close()
        for _ in range(100):
            if server.client_count == 1:
                break
            await asyncio.sleep(0.01)
        assert await b.codes(ClearWaypoints(12)) == [0]
        b.close()

    run(t)


# ----------------------------------------------------------------- framing


def test_split_and_concatenated_writes_answered_in_order() -> None:
    async def t(server: MccServer, robot: FakeRobot) -> None:
        a = await Raw.open(server.port)
        reqs = [AddWaypoint(h, *FRAME.to_latlon(h * 5.0, 0.0)) for h in range(1, 30)]
        reqs += [GetMode(200), GetWaypoints(201, 3, 4)]
        data = b"".join(encode(p) for p in reqs)
        for i in range(0, len(data), 7):  # odd chunk sizes, packets split across writes
            a.writer.write(data[i : i + 7])
            await a.writer.drain()
            await asyncio.sleep(0)
        replies = await a.replies(len(reqs))
        assert [r.header for r in replies] == [p.header for p in reqs]
        assert all(r.error == 0 for r in replies)
        assert isinstance(replies[-2], GetModeResponse) and replies[-2].mode == 2
        wp = replies[-1]
        assert isinstance(wp, GetWaypointsResponse)
        assert (wp.from_index, wp.to_index) == (3, 4)
        expected = tuple((r.lat_deg, r.lon_deg) for r in reqs[2:4])
        assert wp.waypoints == expected
        # Reused headers are fine: responses still come in request order.
        a.send(GetMode(7), GetMode(7), Abort(7))
        assert [type(r).__name__ for r in await a.replies(3)] == [
            "GetModeResponse",
            "GetModeResponse",
            "AbortResponse",
        ]
        a.close()

    run(t)


def test_get_waypoints_from_to_rules() -> None:
    async def t(server: MccServer, robot: FakeRobot) -> None:
        a = await Raw.open(server.port)
        assert await a.codes(GetWaypoints(1, 0, 0)) == [0]
        pts = [FRAME.to_latlon(i * 3.0, 0.0) for i in range(300)]
        for p in pts:
            robot.add_waypoint(*p)
        cases = {
            (0, 0): (1, 0, 300),  # to beyond 255 is sent as 0
            (1, 2): (1, 2, 2),
            (250, 255): (250, 255, 6),
            (5, 3): (0, 0, 0),
            (255, 0): (255, 0, 46),
        }
        for (f, to), (ef, et, n) in cases.items():
            a.send(GetWaypoints(9, f, to))
            (r,) = await a.replies(1)
            assert (r.from_index, r.to_index, len(r.waypoints)) == (ef, et, n), (f, to)
            if n:
                assert r.waypoints[0] == pts[max(f, 1) - 1]
        robot.clear_waypoints()
        for i in range(5):
            robot.add_waypoint(*pts[i])
        for (f, to), expected in {(6, 0): (0, 0, 0), (2, 9): (2, 5, 4), (0, 5): (1, 5, 5)}.items():
            a.send(GetWaypoints(9, f, to))
            (r,) = await a.replies(1)
            assert (r.from_index, r.to_index, len(r.waypoints)) == expected
        a.close()

    run(t)


# ----------------------------------------------------------------- bad clients


def test_unknown_type_gets_0x07_after_earlier_answers_then_close() -> None:
    async def t(server: MccServer, robot: FakeRobot) -> None:
        a = await Raw.open(server.port)
        a.writer.write(encode(GetMode(1)) + encode(ClearWaypoints(2)) + b"\x03\x0a\x01")
        replies = await a.replies(3)
        assert [type(r).__name__ for r in replies] == [
            "GetModeResponse",
            "ClearWaypointsResponse",
            "SystemErrorPacket",
        ]
        assert replies[2].code == 0x07
        assert await a.closed()

    run(t)


def test_garbage_client_while_another_keeps_working() -> None:
    async def t(server: MccServer, robot: FakeRobot) -> None:
        good = await MccClient.connect("127.0.0.1", server.port)
        await good.add_waypoint(LAT0, LON0)
        await good.add_waypoint(*far_point(10.0))
        await good.subscribe(SensorId.GUIDANCE, hz=100)
        before = (robot.waypoints(), robot.mode())
        for garbage in (b"\xff" + bytes(range(256)), b"\x00\x07\x07", b"\x05\x63" * 50):
            bad = await Raw.open(server.port)
            bad.writer.write(garbage)
            (err,) = await bad.replies(1)
            assert err == SystemErrorPacket(0x07)
            assert await bad.closed()
        assert (robot.waypoints(), robot.mode()) == before
        # The good client never noticed.
        await good.add_waypoint(*far_point(20.0))
        assert len((await good.get_waypoints()).points) == 3
        n = 0
        async for item in good.statuses():
            assert isinstance(item.status, GuidanceStatus)
            assert item.status.flags & 0x10  # it holds control
            n += 1
            if n == 3:
                break
        await good.close()

    run(t)


def test_slow_client_loses_whole_statuses_never_responses_then_is_dropped() -> None:
    async def t(server: MccServer, robot: FakeRobot) -> None:
        loop = asyncio.get_running_loop()
        sock = socket.socket()
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        sock.setblocking(False)
        await loop.sock_connect(sock, ("127.0.0.1", server.port))
        decoder = RobotPacketDecoder()

        async def read_some() -> bytes:
            return await asyncio.wait_for(loop.sock_recv(sock, 65536), TIMEOUT)

        subs = b"".join(encode(Subscribe(s, s, 1)) for s in (0x10, 0x11, 0x04, 0x05, 0x06, 0x13))
        await loop.sock_sendall(sock, subs)
        other = await MccClient.connect("127.0.0.1", server.port)
        # Stop reading until the server starts dropping statuses for us.
        stats = server.connection_stats()[0]
        for _ in range(500):
            if stats.statuses_dropped > 50:
                break
            await asyncio.sleep(0.01)
        assert stats.statuses_dropped > 50
        await loop.sock_sendall(sock, encode(GetMode(99)))  # owed even while statuses drop
        assert await other.get_mode() == Mode.MANUAL  # the rest of the server is fine
        # Read for a while: whole packets only, every response there, in order.
        packets: list[Any] = []
        while GetModeResponse(99, 2, 0) not in packets:
            data = await read_some()
            assert data
            decoder.feed(data)
            packets.extend(decoder)
        replies = [p for p in packets if not isinstance(p, Status)]
        assert [r.header for r in replies] == [0x10, 0x11, 0x04, 0x05, 0x06, 0x13, 99]
        assert all(r.error == 0 for r in replies)
        assert len(packets) - len(replies) > 100
        # Now stop reading for good: dropped once its buffer stayed full for drop_after_s.
        for _ in range(500):
            if server.client_count == 1:
                break
            await asyncio.sleep(0.01)
        assert server.client_count == 1
        while data := await read_some():  # what was sent before the drop is whole packets
            decoder.feed(data)
            list(decoder)
        decoder.end_of_stream()
        sock.close()
        await other.close()

    run(t, scale=20.0, buffer_limit_bytes=2048, drop_after_s=1.0, send_buffer_bytes=4096)


# ----------------------------------------------------------------- subscriptions


def test_statuses_coalesced_per_tick_and_stale_sensors_silent() -> None:
    async def t(server: MccServer, robot: FakeRobot) -> None:
        c = await MccClient.connect("127.0.0.1", server.port)
        for s in (SensorId.GPS, SensorId.MAGNETOMETER, SensorId.DIFFERENTIAL):
            await c.subscribe(s, hz=100)
        await c.subscribe(SensorId.BATTERY, period_ticks=2)
        await c.subscribe(SensorId.AIM, hz=100)  # only in auto with a segment: silent here
        seen: dict[SensorId, int] = {}
        async for item in c.statuses():
            seen[item.status.SENSOR] = seen.get(item.status.SENSOR, 0) + 1
            if sum(seen.values()) >= 140:
                break
        stats = server.connection_stats()[0]
        assert set(seen) == {
            SensorId.GPS,
            SensorId.MAGNETOMETER,
            SensorId.DIFFERENTIAL,
            SensorId.BATTERY,
        }
        # Equal periods share a tick: one write carries the three 100 Hz statuses.
        assert stats.statuses_sent >= 3 * (stats.writes - 8)
        assert abs(seen[SensorId.GPS] - 2 * seen[SensorId.BATTERY]) <= 3
        # A sensor whose sample goes stale falls silent; cancelled ones too.
        robot.freeze(SensorId.MAGNETOMETER)
        await c.cancel(SensorId.GPS)
        await asyncio.sleep(0.1)
        while not c._statuses.empty():
            c._statuses.get_nowait()
        later: set[SensorId] = set()
        n = 0
        async for item in c.statuses():
            later.add(item.status.SENSOR)
            n += 1
            if n >= 30:
                break
        assert later == {SensorId.DIFFERENTIAL, SensorId.BATTERY}
        await c.close()
        for _ in range(100):
            if server.client_count == 0:
                break
            await asyncio.sleep(0.01)
        assert server.client_count == 0

    run(t, FakeRobotParams(stale_after_s=0.05))


def test_system_errors_broadcast_to_every_client() -> None:
    async def t(server: MccServer, robot: FakeRobot) -> None:
        got: list[int] = []
        a = await MccClient.connect("127.0.0.1", server.port, on_system_error=got.append)
        b = await Raw.open(server.port)
        await a.get_mode()
        b.send(GetMode(1))
        await b.replies(1)
        robot.emit_error(SystemErrorCode.BATTERY_LOW)
        assert await b.replies(1) == [SystemErrorPacket(1)]
        it = a.system_errors().__aiter__()
        assert await asyncio.wait_for(it.__anext__(), TIMEOUT) == 1
        assert got == [1]
        await a.close()
        b.close()

    run(t)


# ----------------------------------------------------------------- the client library


def test_client_headers_cycle_and_refusals_are_typed() -> None:
    async def t(server: MccServer, robot: FakeRobot) -> None:
        c = await MccClient.connect("127.0.0.1", server.port)
        modes = await asyncio.gather(*(c.get_mode() for _ in range(600)))
        assert modes == [Mode.MANUAL] * 600
        assert c._next_header == (600 % 254) + 1
        try:
            await c.subscribe(SensorId.IOCARD, hz=1)
        except CommandRefused as e:
            assert (e.code, e.meaning) == (4, "not supported")
            assert "0x04" in str(e)
        else:
            raise AssertionError("IOcard subscription was accepted")
        await c.close()

    run(t)


def test_client_keepalive_when_idle() -> None:
    async def t(server: MccServer, robot: FakeRobot) -> None:
        c = await MccClient.connect("127.0.0.1", server.port, keepalive_s=0.05)
        await asyncio.sleep(0.4)
        stats = server.connection_stats()[0]
        assert stats.bytes_in >= 2 * 4  # several Get mode requests
        assert stats.bytes_in % 2 == 0
        assert robot.last_heard_wall > 0
        await c.close()

    run(t)


def test_many_clients_each_get_their_statuses_and_answers() -> None:
    async def body(server: MccServer, robot: FakeRobot) -> None:
        clients = [await MccClient.connect("127.0.0.1", server.port) for _ in range(30)]
        try:
            for i, c in enumerate(clients):
                await c.subscribe(SensorId.POSE if i % 2 else SensorId.GUIDANCE, hz=50)
            assert server.client_count == 30

            async def first_status(c: MccClient) -> Status:
                async for item in c.statuses():
                    return item.status
                raise AssertionError("no status")

            got = await asyncio.gather(*(first_status(c) for c in clients))
            assert all(
                isinstance(s, PoseStatus if i % 2 else GuidanceStatus) for i, s in enumerate(got)
            )
            modes = await asyncio.gather(*(c.get_mode() for c in clients))
            assert set(modes) == {robot.mode()}
        finally:
            for c in clients:
                await c.close()

    run(body)
