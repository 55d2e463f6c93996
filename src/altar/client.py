"""MCC-side client library (asyncio) for the ALTAR protocol v1.

    async with await MccClient.connect("127.0.0.1", 7310) as mcc:
        await mcc.subscribe(SensorId.POSE, hz=10)
        await mcc.add_waypoint(57.0147, 9.9860)        # CommandRefused on a non-zero error byte
        async for item in mcc.statuses():               # TimedStatus(t_unix_s, status)
            ...

Commands are awaitable and matched to their responses by header (headers cycle 0x01–0xFE; at most
254 are in flight, so a header is never reused before its response came back). A keep-alive sends
Get mode when no request went out for a second (wall time), so the robot can tell a live MCC from a
lost one.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
import socket
import ssl
import ssl as ssl_module  # the `ssl` parameter of connect() hides the module there
import time
from collections import deque
from collections.abc import AsyncIterator, Callable
from dataclasses import dataclass

from altar.protocol import (
    RESPONSE_FOR,
    Abort,
    AddWaypoint,
    Cancel,
    ClearWaypoints,
    GetMode,
    GetModeResponse,
    GetWaypoints,
    GetWaypointsResponse,
    Mode,
    ProtocolError,
    Request,
    Response,
    RobotPacketDecoder,
    SensorId,
    SetDifferential,
    SetMode,
    Status,
    Subscribe,
    SystemErrorPacket,
    encode,
    response_meaning,
)
from altar.protocol.codes import MAX_COMMAND_HEADER, MIN_COMMAND_HEADER, TICK_S


class CommandRefused(Exception):
    """The robot answered a request with a non-zero error byte."""

    def __init__(self, request: Request, code: int) -> None:
        self.request = request
        self.code = code
        self.meaning = response_meaning(code)
        super().__init__(f"{type(request).__name__} refused: 0x{code:02X} {self.meaning}")


class ConnectionLost(ConnectionError):
    """The connection closed (or broke the protocol) before the answer came."""


@dataclass(frozen=True, slots=True)
class TimedStatus:
    """A status and the wall time (Unix seconds) it was received."""

    t_unix_s: float
    status: Status


@dataclass(frozen=True, slots=True)
class WaypointList:
    """Get waypoints' answer: effective 1-based from/to (0 = none / to the end) and the points."""

    from_index: int
    to_index: int
    points: tuple[tuple[float, float], ...]


_END = object()

#: A TLS robot that closes a connection before sending a byte has refused the client after the
#: handshake: its certificate passed the CA, so the allowlist is what is left (docs/security.md).
_REFUSED_AFTER_HANDSHAKE = (
    "the robot closed the connection right after the TLS handshake, before answering: it "
    "most likely refused this MCC's certificate name (not on its --allow-client list; the "
    "robot's log names the refusal)"
)


class MccClient:
    def __init__(
        self,
        reader: asyncio.StreamReader,
        writer: asyncio.StreamWriter,
        *,
        keepalive_s: float | None = 1.0,
        status_queue_size: int = 10_000,
        on_system_error: Callable[[int], None] | None = None,
    ) -> None:
        self._reader = reader
        self._writer = writer
        self._decoder = RobotPacketDecoder()
        self._pending: deque[tuple[Request, asyncio.Future[Response]]] = deque()
        self._in_flight = asyncio.Semaphore(MAX_COMMAND_HEADER - MIN_COMMAND_HEADER + 1)
        self._next_header = MIN_COMMAND_HEADER
        self._statuses: asyncio.Queue[TimedStatus | object] = asyncio.Queue(status_queue_size)
        self._errors: asyncio.Queue[int | object] = asyncio.Queue()
        self._on_system_error = on_system_error
        self._last_sent = time.monotonic()
        self._closed: BaseException | None = None
        self.statuses_dropped = 0
        self.bytes_received = 0
        self._read_task = asyncio.create_task(self._read_loop())
        self._keepalive_task = (
            asyncio.create_task(self._keepalive(keepalive_s)) if keepalive_s else None
        )

    @classmethod
    async def connect(
        cls,
        host: str = "127.0.0.1",
        port: int = 7310,
        *,
        timeout_s: float = 5.0,
        keepalive_s: float | None = 1.0,
        status_queue_size: int = 10_000,
        on_system_error: Callable[[int], None] | None = None,
        ssl: ssl.SSLContext | None = None,
        server_hostname: str | None = None,
    ) -> MccClient:
        """Open a connection; with `ssl` (altar.tls.client_context) over mutual TLS.

        `server_hostname` is the name the robot's certificate must carry (default: `host`);
        pass `altar.tls.ROBOT_HOSTNAME` when dialling the robot by an address it does not list.
        """
        if ssl is None:
            if server_hostname is not None:
                raise ValueError("server_hostname needs a TLS context (ssl=...)")
            opening = asyncio.open_connection(host, port)
        else:
            opening = asyncio.open_connection(
                host, port, ssl=ssl, server_hostname=server_hostname or host
            )
        try:
            reader, writer = await asyncio.wait_for(opening, timeout_s)
        except (ConnectionResetError, ssl_module.SSLError) as e:
            plain_peer = isinstance(e, ConnectionResetError) or "WRONG_VERSION" in str(e)
            if ssl is None or isinstance(e, ssl_module.SSLCertVerificationError) or not plain_peer:
                raise
            # asyncio reports a peer that hangs up mid-handshake with an empty
            # ConnectionResetError: what a plain robot does with a TLS ClientHello.
            raise ConnectionResetError(
                "the robot closed the connection during the TLS handshake: it does not seem to "
                "serve TLS on this port (try without --tls)"
            ) from e
        sock = writer.get_extra_info("socket")
        if sock is not None:
            with contextlib.suppress(OSError):
                sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        return cls(
            reader,
            writer,
            keepalive_s=keepalive_s,
            status_queue_size=status_queue_size,
            on_system_error=on_system_error,
        )

    async def __aenter__(self) -> MccClient:
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.close()

    async def close(self) -> None:
        for task in (self._keepalive_task, self._read_task):
            if task is not None:
                task.cancel()
                with contextlib.suppress(asyncio.CancelledError, Exception):
                    await task
        self._fail(ConnectionLost("client closed"))
        self._writer.close()
        with contextlib.suppress(OSError, ConnectionError):
            await self._writer.wait_closed()

    @property
    def closed(self) -> bool:
        return self._closed is not None

    def set_system_error_listener(self, listener: Callable[[int], None] | None) -> None:
        """Call `listener(code)` for each system error as it is decoded — in stream order with
        the responses, which `system_errors()` (a queue of its own) cannot promise."""
        self._on_system_error = listener

    # ---------------------------------------------------------------- requests
    async def request(self, make: Callable[[int], Request], *, check: bool = True) -> Response:
        """Send `make(header)` and await its response; CommandRefused if its error byte ≠ 0."""
        async with self._in_flight:
            if self._closed is not None:
                raise ConnectionLost(str(self._closed))
            header = self._next_header
            self._next_header = header + 1 if header < MAX_COMMAND_HEADER else MIN_COMMAND_HEADER
            req = make(header)
            fut: asyncio.Future[Response] = asyncio.get_running_loop().create_future()
            self._pending.append((req, fut))
            self._writer.write(encode(req))
            self._last_sent = time.monotonic()
            response = await fut
        if check and response.error != 0:
            raise CommandRefused(req, response.error)
        return response

    async def subscribe(
        self, sensor: SensorId | int, *, hz: float | None = None, period_ticks: int | None = None
    ) -> None:
        """Subscribe at `hz` (rounded to whole 10 ms ticks) or every `period_ticks` × 10 ms."""
        if period_ticks is None:
            if hz is None or not (hz > 0 and math.isfinite(hz)):
                raise ValueError(f"subscribe needs a positive rate, got hz={hz!r}")
            period_ticks = max(1, round(1.0 / (hz * TICK_S)))
        ticks = period_ticks
        await self.request(lambda h: Subscribe(h, int(sensor), ticks))

    async def cancel(self, sensor: SensorId | int) -> None:
        await self.request(lambda h: Cancel(h, int(sensor)))

    async def set_mode(self, mode: Mode | int) -> None:
        await self.request(lambda h: SetMode(h, int(mode)))

    async def get_mode(self) -> int:
        """The robot's operation mode (a `Mode` value when it is one of 1–3)."""
        response = await self.request(GetMode)
        assert isinstance(response, GetModeResponse)
        try:
            return Mode(response.mode)
        except ValueError:
            return response.mode

    async def abort(self) -> None:
        await self.request(Abort)

    async def drive(self, linear_mps: float, angular_radps: float) -> None:
        await self.request(lambda h: SetDifferential(h, linear_mps, angular_radps))

    async def add_waypoint(self, lat_deg: float, lon_deg: float) -> None:
        await self.request(lambda h: AddWaypoint(h, lat_deg, lon_deg))

    async def clear_waypoints(self) -> None:
        await self.request(ClearWaypoints)

    async def get_waypoints(self, from_index: int = 0, to_index: int = 0) -> WaypointList:
        response = await self.request(lambda h: GetWaypoints(h, from_index, to_index))
        assert isinstance(response, GetWaypointsResponse)
        return WaypointList(response.from_index, response.to_index, response.waypoints)

    # ---------------------------------------------------------------- streams from the robot
    async def statuses(self) -> AsyncIterator[TimedStatus]:
        """Statuses as they arrive; ends when the connection closes."""
        while True:
            item = await self._statuses.get()
            if item is _END:
                self._statuses.put_nowait(_END)  # let other iterators end too
                return
            assert isinstance(item, TimedStatus)
            yield item

    async def system_errors(self) -> AsyncIterator[int]:
        """System error codes as they arrive; ends when the connection closes."""
        while True:
            item = await self._errors.get()
            if item is _END:
                self._errors.put_nowait(_END)
                return
            assert isinstance(item, int)
            yield item

    # ---------------------------------------------------------------- internals
    async def _read_loop(self) -> None:
        reason: BaseException = ConnectionLost("the robot closed the connection")
        tls = self._writer.get_extra_info("ssl_object") is not None
        try:
            while True:
                data = await self._reader.read(65536)
                if not data:
                    if tls and self.bytes_received == 0:
                        reason = ConnectionLost(_REFUSED_AFTER_HANDSHAKE)
                    self._decoder.end_of_stream()
                    break
                if not tls and self.bytes_received == 0 and self._tls_answer(data):
                    reason = ConnectionLost(
                        "the robot answered with TLS: it serves mutual TLS only (connect "
                        "with its key folder, e.g. altar mcc --tls DIR)"
                    )
                    break
                self.bytes_received += len(data)
                self._decoder.feed(data)
                now = time.time()
                for packet in self._decoder:
                    self._dispatch(packet, now)
        except ProtocolError as exc:
            reason = ConnectionLost(f"protocol error from the robot: {exc}")
        except ConnectionResetError as exc:
            refused = tls and self.bytes_received == 0
            reason = ConnectionLost(
                _REFUSED_AFTER_HANDSHAKE if refused else f"connection broke: {exc}"
            )
        except (OSError, ConnectionError) as exc:
            reason = ConnectionLost(f"connection broke: {exc}")
        finally:
            self._fail(reason)

    def _tls_answer(self, data: bytes) -> bool:
        """The first bytes from a plain connection are a TLS record, not an answer."""
        from altar.server_tls import looks_like_tls

        first_header = self._pending[0][0].header if self._pending else None
        return looks_like_tls(data) and data[0] != first_header

    def _dispatch(self, packet: object, now: float) -> None:
        if isinstance(packet, SystemErrorPacket):
            self._errors.put_nowait(packet.code)
            if self._on_system_error is not None:
                self._on_system_error(packet.code)
            return
        if isinstance(packet, Response):
            if not self._pending:
                raise ProtocolError(self._decoder.offset, packet.header, "unexpected response")
            req, fut = self._pending[0]
            if packet.header != req.header or not isinstance(packet, RESPONSE_FOR[type(req)]):
                raise ProtocolError(
                    self._decoder.offset, packet.header, f"response does not answer {req!r}"
                )
            self._pending.popleft()
            if not fut.done():
                fut.set_result(packet)
            return
        assert isinstance(packet, Status)
        if self._statuses.full():
            self._statuses.get_nowait()
            self.statuses_dropped += 1
        self._statuses.put_nowait(TimedStatus(now, packet))

    def _fail(self, reason: BaseException) -> None:
        if self._closed is None:
            self._closed = reason
            for _, fut in self._pending:
                if not fut.done():
                    fut.set_exception(ConnectionLost(str(reason)))
            self._pending.clear()
            for q in (self._statuses, self._errors):
                if q.full():
                    q.get_nowait()
                q.put_nowait(_END)
            if self._keepalive_task is not None:
                self._keepalive_task.cancel()

    async def _keepalive(self, period_s: float) -> None:
        while self._closed is None:
            idle = time.monotonic() - self._last_sent
            if idle < period_s:
                await asyncio.sleep(period_s - idle)
                continue
            with contextlib.suppress(ConnectionLost, CommandRefused):
                await self.request(GetMode)
