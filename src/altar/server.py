"""Robot-side MCC server (asyncio): the contract's control rule, subscriptions and error replies.

The server talks to the robot only through `RobotInterface`, which the onboard runtime implements
(and `altar.fake_robot.FakeRobot` in memory). Wire checks the contract fixes (NaN, control, known
sensors, ranges) are made here in the contract's order; the robot makes the state checks (refusals)
and the mission checks (distance from the origin, geofence, list capacity).

Time: status periods and staleness run on the robot's clock (`clock`, seconds; `time_scale` robot
seconds per wall second tells how long to sleep); the slow-client timer counts wall seconds.

The control rule, link-loss times, arming and subscription due times live in the sans-IO
`altar.mission.session.MissionSession` (shared with the MAVLink endpoint when the runtime gives
one); this module only moves bytes and applies the contract's wire checks.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import math
import socket
import ssl
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

from altar.mission.session import MissionSession
from altar.protocol import (
    Abort,
    AbortResponse,
    AddWaypoint,
    AddWaypointResponse,
    Cancel,
    CancelResponse,
    ClearWaypoints,
    ClearWaypointsResponse,
    DiagnosticsStatus,
    GetMode,
    GetModeResponse,
    GetWaypoints,
    GetWaypointsResponse,
    GuidanceFlag,
    GuidanceStatus,
    Mode,
    ProtocolError,
    Request,
    RequestDecoder,
    Response,
    ResponseCode,
    SensorId,
    SetDifferential,
    SetDifferentialResponse,
    SetMode,
    SetModeResponse,
    Status,
    Subscribe,
    SubscribeResponse,
    SystemErrorCode,
    SystemErrorPacket,
    encode,
)
from altar.protocol.codes import (
    MAX_ANGULAR_RADPS,
    MAX_LAT_DEG,
    MAX_LINEAR_MPS,
    MAX_LON_DEG,
    MAX_PERIOD_TICKS,
    MAX_WAYPOINTS_IN_RESPONSE,
    MIN_LAT_DEG,
    MIN_LON_DEG,
    MIN_PERIOD_TICKS,
    NOT_IMPLEMENTED_SENSORS,
    TICK_S,
)

log = logging.getLogger("altar.server")

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 7310
#: A TLS client that has not finished its handshake by then is dropped.
TLS_HANDSHAKE_TIMEOUT_S = 10.0


# --------------------------------------------------------------------------- the robot interface


@dataclass(frozen=True, slots=True)
class Outcome:
    """What the robot answers to a command: a response code and, when refused, why (for logs)."""

    code: ResponseCode = ResponseCode.ACCEPTED
    reason: str = ""

    @property
    def accepted(self) -> bool:
        return self.code == ResponseCode.ACCEPTED


ACCEPTED = Outcome()


@dataclass(frozen=True, slots=True)
class Sample:
    """The latest sample of one sensor, as it goes on the wire.

    `t_s` is the robot-clock time of the measurement; the server does not send it once it is older
    than `max_age_s` (silence means stale).
    """

    t_s: float
    status: Status
    max_age_s: float


class RobotInterface(Protocol):
    """What the server needs from the robot. The onboard runtime implements it."""

    def mode(self) -> Mode:
        """The current operation mode."""
        ...

    def set_mode(self, mode: Mode) -> Outcome:
        """Switch mode; refuse (0x05, with a reason) e.g. auto without a heading calibration."""
        ...

    def abort(self) -> None:
        """Zero speed at once, mode 2; the list and the cursor are kept. Never refused."""
        ...

    def drive(self, linear_mps: float, angular_radps: float) -> Outcome:
        """Manual command in true units (already range-checked). Feeds the dead-man (wall time).

        Mode 1 → 2 first; mode 3 stays. Refused (0x05) during an uncleared safety stop.
        """
        ...

    def add_waypoint(self, lat_deg: float, lon_deg: float) -> Outcome:
        """Append (lat/lon already checked finite and in the UTM domain).

        0x03 if farther than the maximum from the mission origin or outside the geofence, 0x06 if
        the list is full; a waypoint closer than 0.1 m to the previous one is accepted and merged.
        """
        ...

    def clear_waypoints(self) -> None:
        """Empty the list, reset the cursor; a vehicle in auto stops and the mode becomes 2."""
        ...

    def waypoints(self) -> Sequence[tuple[float, float]]:
        """The whole list, (lat_deg, lon_deg) each."""
        ...

    def latest(self, sensor: SensorId) -> Sample | None:
        """The latest sample of an implemented sensor, None if it has produced none (or, for Aim,
        when not in auto with an active segment). Guidance bit4 is set by the server per client."""
        ...

    def diagnostics(self) -> DiagnosticsStatus:
        """Status 0x15: the chain's health as it stands now (NaN / defaults before the chain
        knows). Always current, so never stale; the server sends it whenever it is due."""
        ...

    def heard_from_mcc(self) -> None:
        """A well-formed request arrived (any client): feeds the link-loss watchdog (wall time)."""
        ...

    def set_error_listener(self, listener: Callable[[SystemErrorCode], None] | None) -> None:
        """The server registers here the callback that broadcasts a system error to every client."""
        ...


# --------------------------------------------------------------------------- server


@dataclass(slots=True)
class ConnectionStats:
    """Per-connection counters (application bytes; one write is one TCP segment with NODELAY)."""

    peer: str
    bytes_in: int = 0
    bytes_out: int = 0
    writes: int = 0
    statuses_sent: int = 0
    statuses_dropped: int = 0


class _Connection(asyncio.Protocol):
    def __init__(self, server: MccServer) -> None:
        self.server = server
        self.decoder = RequestDecoder()
        self.transport: asyncio.Transport | None = None
        self.full_since: float | None = None  # wall time the write buffer went over its limit
        self.closing = False
        self.stats = ConnectionStats("?")
        self._identity: str | None = None

    # -- asyncio callbacks
    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        assert isinstance(transport, asyncio.Transport)
        self.transport = transport
        if not self.server._admit(transport):
            # A client of the CA that is not on the allowlist: gone before it can send anything.
            self.closing = True
            transport.abort()
            return
        sock = transport.get_extra_info("socket")
        if sock is not None:
            with contextlib.suppress(OSError):
                sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                if self.server.send_buffer_bytes:
                    sock.setsockopt(
                        socket.SOL_SOCKET, socket.SO_SNDBUF, self.server.send_buffer_bytes
                    )
        transport.set_write_buffer_limits(high=self.server.buffer_limit_bytes)
        peer = transport.get_extra_info("peername")
        self.stats = ConnectionStats(f"{peer[0]}:{peer[1]}" if peer else "?")
        self.server._connections.append(self)
        self.server.session.join(self, self.server.current_tick, self.server.wall())
        if self.server.session.restart_pending:
            # A restarted robot tells each newcomer first (the runtime repeats it every 1 s).
            self._write(encode(SystemErrorPacket(SystemErrorCode.RUNTIME_RESTARTED)))

    def connection_lost(self, exc: Exception | None) -> None:
        self.closing = True
        self.server._forget(self)

    def pause_writing(self) -> None:
        # The client stopped reading: stop reading its requests too, so the responses we owe it
        # stay bounded, and start the wall-clock timer that drops it.
        self.full_since = self.server.wall()
        if self.transport is not None:
            self.transport.pause_reading()

    def resume_writing(self) -> None:
        self.full_since = None
        if self.transport is not None and not self.closing:
            self.transport.resume_reading()

    def data_received(self, data: bytes) -> None:
        if self.closing:
            return
        # Any bytes feed the link-loss watchdog (wall time).
        self.server.session.heard(self, self.server.wall())
        self.stats.bytes_in += len(data)
        self.decoder.feed(data)
        out = bytearray()
        try:
            for request in self.decoder:
                response = self.server._handle(self, request)
                if self.server.request_tap is not None:
                    self.server.request_tap(self.peer_identity(), request, response)
                out += encode(response)
        except ProtocolError:
            out += encode(SystemErrorPacket(SystemErrorCode.UNKNOWN_COMMAND))
            self._write(bytes(out))
            self.close()
            return
        if out:
            self._write(bytes(out))

    def peer_identity(self) -> str:
        """The client's certificate name on a TLS link, else its address (for the recorder)."""
        if self._identity is None:
            self._identity = self.stats.peer
            if self.server.ssl is not None and self.transport is not None:
                from altar.tls import peer_name

                name = peer_name(self.transport.get_extra_info("ssl_object"))
                if name:
                    self._identity = f"{name} ({self.stats.peer})"
        return self._identity

    # -- writing
    def _write(self, data: bytes) -> None:
        if self.transport is None or self.transport.is_closing():
            return
        self.transport.write(data)
        self.stats.bytes_out += len(data)
        self.stats.writes += 1

    def write_statuses(self, data: bytes, count: int) -> None:
        if self.full_since is not None:
            self.stats.statuses_dropped += count
            return
        self._write(data)
        self.stats.statuses_sent += count

    def close(self) -> None:
        self.closing = True
        if self.transport is not None:
            self.transport.close()
        self.server._forget(self)


class MccServer:
    """Listens for MCC clients and serves one robot. Use `async with MccServer(robot) as s:`."""

    def __init__(
        self,
        robot: RobotInterface,
        host: str = DEFAULT_HOST,
        port: int = DEFAULT_PORT,
        *,
        clock: Callable[[], float] = time.monotonic,
        time_scale: float = 1.0,
        buffer_limit_bytes: int = 64 * 1024,
        drop_after_s: float = 5.0,
        send_buffer_bytes: int | None = None,
        ssl: ssl.SSLContext | None = None,
        allowed_clients: frozenset[str] | None = None,
        session: MissionSession | None = None,
        wall: Callable[[], float] = time.monotonic,
    ) -> None:
        if not (time_scale > 0.0 and math.isfinite(time_scale)):
            raise ValueError(f"time_scale must be positive and finite, got {time_scale!r}")
        if buffer_limit_bytes <= 0:
            raise ValueError(f"buffer_limit_bytes must be positive, got {buffer_limit_bytes!r}")
        self.robot = robot
        self.host = host
        self.port = port
        self.clock = clock
        self.time_scale = time_scale
        self.buffer_limit_bytes = buffer_limit_bytes
        self.drop_after_s = drop_after_s
        # Optional SO_SNDBUF: a small kernel buffer makes a slow link lose stale statuses
        # instead of queueing seconds of them.
        self.send_buffer_bytes = send_buffer_bytes
        # TLS (altar.tls.server_context): the handshake requires a client certificate of the CA;
        # the allowlist (given here, or carried by the context) narrows it to named clients.
        self.ssl = ssl
        if allowed_clients is None and ssl is not None:
            allowed_clients = getattr(ssl, "allowed_clients", None)
        if allowed_clients is not None and ssl is None:
            raise ValueError("allowed_clients needs a TLS context (ssl=...)")
        self.allowed_clients = allowed_clients
        self.refused_clients = 0
        #: The flight recorder's hook: (peer identity, request, response) for every request.
        self.request_tap: Callable[[str, Request, Response], None] | None = None
        self.current_tick = 0
        self._connections: list[_Connection] = []
        #: The control rule and the schedules; shared with the MAVLink endpoint if given.
        self.session = session if session is not None else MissionSession()
        #: Wall clock (monotonic s): link loss and slow clients count wall seconds.
        self.wall = wall
        self._server: asyncio.Server | None = None
        self._gates: set[asyncio.Task[None]] = set()  # TLS connections not yet handed over
        self._ticker: asyncio.Task[None] | None = None
        self._t0 = 0.0
        self.closed_stats: list[ConnectionStats] = []
        # After a stall, send at most this many due statuses per sensor at once (N ticks of a
        # scaled clock can pass within one wall tick).
        self._max_burst = max(1, math.ceil(time_scale))

    # -- lifecycle
    async def start(self) -> None:
        loop = asyncio.get_running_loop()

        def connection() -> asyncio.Protocol:
            return _Connection(self)

        factory = connection
        if self.ssl is not None:
            # Plain TCP first, TLS after a look at the first byte (altar.server_tls): a plain
            # client is refused at once instead of after the handshake timeout.
            from altar.server_tls import TlsGate

            context = self.ssl

            def gate() -> asyncio.Protocol:
                return TlsGate(context, TLS_HANDSHAKE_TIMEOUT_S, connection, self._gates)

            factory = gate
        self._server = await loop.create_server(factory, self.host, self.port, reuse_address=True)
        sock = self._server.sockets[0]
        self.port = sock.getsockname()[1]
        self.robot.set_error_listener(self.broadcast_error)
        self._t0 = self.clock()
        self._ticker = asyncio.create_task(self._tick_loop())

    async def close(self) -> None:
        self.robot.set_error_listener(None)
        if self._ticker is not None:
            self._ticker.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._ticker
        for gate in list(self._gates):
            gate.cancel()
        for conn in list(self._connections):
            conn.close()
        if self._server is not None:
            self._server.close()
            await self._server.wait_closed()

    async def serve_forever(self) -> None:
        assert self._server is not None, "call start() first"
        await self._server.serve_forever()

    async def __aenter__(self) -> MccServer:
        await self.start()
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.close()

    # -- bookkeeping
    @property
    def client_count(self) -> int:
        return len(self._connections)

    def connection_stats(self) -> list[ConnectionStats]:
        """Counters of the open connections, then of the closed ones."""
        return [c.stats for c in self._connections] + self.closed_stats

    def _admit(self, transport: asyncio.Transport) -> bool:
        if self.allowed_clients is None:
            return True
        from altar.tls import check_allowed  # only TLS servers pay for importing cryptography

        ssl_object = transport.get_extra_info("ssl_object")
        if check_allowed(ssl_object, self.allowed_clients):
            return True
        self.refused_clients += 1
        from altar.server_tls import peer_text
        from altar.tls import peer_subject

        log.warning(
            "refused TLS client %s from %s: its certificate name is not on the allowlist (%s)",
            peer_subject(ssl_object),
            peer_text(transport),
            ", ".join(sorted(self.allowed_clients)),
        )
        return False

    def _forget(self, conn: _Connection) -> None:
        if conn in self._connections:
            self._connections.remove(conn)
            self.closed_stats.append(conn.stats)
        # A controlling MCC that disconnects is as lost as a silent one (the session keeps
        # counting from its last packet until another client takes control).
        self.session.leave(conn)

    def controller_silent_s(self) -> float | None:
        """Wall seconds since Mission Control was last heard: the client holding control; after
        it disconnected (and until another takes control), any client. None: no MCC has taken
        control. The robot's link-loss failsafe reads it."""
        return self.session.controller_silent_s(self.wall())

    def release_control(self) -> None:
        """Free control for the next commanding client (a lost MCC no longer holds it)."""
        self.session.release_control()

    def broadcast_error(self, code: SystemErrorCode) -> None:
        """Send a system error to every connected client (even one whose buffer is full)."""
        data = encode(SystemErrorPacket(int(code)))
        for conn in list(self._connections):
            conn._write(data)

    # -- requests
    def _refused_for_control(self, conn: _Connection) -> bool:
        return not self.session.may_command(conn)

    def _take_control(self, conn: _Connection, outcome: Outcome) -> None:
        # Control is taken by the first *accepted* commanding request: a rejected one changes
        # nothing.
        self.session.commanded(conn, outcome.accepted)

    def _handle(self, conn: _Connection, req: Request) -> Response:
        self.robot.heard_from_mcc()
        h = req.header
        if isinstance(req, Subscribe):
            code = _sensor_check(req.sensor_id)
            if code == ResponseCode.ACCEPTED and not (
                MIN_PERIOD_TICKS <= req.period_ticks <= MAX_PERIOD_TICKS
            ):
                code = ResponseCode.OUT_OF_RANGE
            if code == ResponseCode.ACCEPTED:
                self.session.subscribe(
                    conn, SensorId(req.sensor_id), req.period_ticks, self.current_tick
                )
            return SubscribeResponse(h, code)
        if isinstance(req, Cancel):
            code = _sensor_check(req.sensor_id)
            if code == ResponseCode.ACCEPTED:
                self.session.cancel(conn, SensorId(req.sensor_id))
            return CancelResponse(h, code)
        if isinstance(req, GetMode):
            return GetModeResponse(h, int(self.robot.mode()), ResponseCode.ACCEPTED)
        if isinstance(req, Abort):
            self.robot.abort()
            self.session.disarm()
            return AbortResponse(h, ResponseCode.ACCEPTED)
        if isinstance(req, GetWaypoints):
            return _waypoints_response(h, req, self.robot.waypoints())
        if isinstance(req, SetMode):
            outcome = self._set_mode(conn, req)
            return SetModeResponse(h, outcome.code)
        if isinstance(req, SetDifferential):
            outcome = self._drive(conn, req)
            return SetDifferentialResponse(h, outcome.code)
        if isinstance(req, AddWaypoint):
            outcome = self._add_waypoint(conn, req)
            return AddWaypointResponse(h, outcome.code)
        assert isinstance(req, ClearWaypoints)
        if self._refused_for_control(conn):
            return ClearWaypointsResponse(h, ResponseCode.REFUSED)
        self.robot.clear_waypoints()
        self._take_control(conn, ACCEPTED)
        return ClearWaypointsResponse(h, ResponseCode.ACCEPTED)

    def _set_mode(self, conn: _Connection, req: SetMode) -> Outcome:
        if self._refused_for_control(conn):
            return Outcome(ResponseCode.REFUSED, "another client holds control")
        if req.mode not in (1, 2, 3):
            return Outcome(ResponseCode.OUT_OF_RANGE, f"mode {req.mode} is not 1–3")
        outcome = self.robot.set_mode(Mode(req.mode))
        self._take_control(conn, outcome)
        if outcome.accepted:
            # Set mode arms implicitly: MAVLink's arming rule changes nothing of protocol v1.
            self.session.arm()
        return outcome

    def _drive(self, conn: _Connection, req: SetDifferential) -> Outcome:
        v, w = req.linear_mps, req.angular_radps
        if not (math.isfinite(v) and math.isfinite(w)):
            return Outcome(ResponseCode.MALFORMED, "speed NaN or infinite")
        if self._refused_for_control(conn):
            return Outcome(ResponseCode.REFUSED, "another client holds control")
        if abs(v) > MAX_LINEAR_MPS or abs(w) > MAX_ANGULAR_RADPS:
            return Outcome(ResponseCode.OUT_OF_RANGE, f"speeds ({v}, {w}) beyond the limits")
        outcome = self.robot.drive(v, w)
        self._take_control(conn, outcome)
        return outcome

    def _add_waypoint(self, conn: _Connection, req: AddWaypoint) -> Outcome:
        lat, lon = req.lat_deg, req.lon_deg
        if not (math.isfinite(lat) and math.isfinite(lon)):
            return Outcome(ResponseCode.MALFORMED, "coordinate NaN or infinite")
        if self._refused_for_control(conn):
            return Outcome(ResponseCode.REFUSED, "another client holds control")
        if not (MIN_LAT_DEG <= lat <= MAX_LAT_DEG and MIN_LON_DEG <= lon <= MAX_LON_DEG):
            return Outcome(ResponseCode.OUT_OF_RANGE, f"({lat}, {lon}) outside the UTM domain")
        outcome = self.robot.add_waypoint(lat, lon)
        self._take_control(conn, outcome)
        return outcome

    # -- statuses
    async def _tick_loop(self) -> None:
        last = -1
        while True:
            now = self.clock()
            tick = int((now - self._t0) / TICK_S)
            if tick <= last:
                target = self._t0 + (last + 1) * TICK_S
                await asyncio.sleep(max(0.0, (target - now) / self.time_scale))
                continue
            last = tick
            self.current_tick = tick
            try:
                self._send_due(tick, now)
            except Exception as exc:  # a robot bug must not silence every client
                print(f"altar server: status tick failed: {exc!r}")

    def _send_due(self, tick: int, now: float) -> None:
        wall = self.wall()
        cache: dict[SensorId, tuple[bytes, bytes] | None] = {}
        session = self.session
        for conn in list(self._connections):
            if conn.full_since is not None and wall - conn.full_since >= self.drop_after_s:
                self._drop(conn)
                continue
            due = session.due(conn, tick, self._max_burst)
            if not due:
                continue
            parts: list[bytes] = []
            count = 0
            holds = session.holds_control(conn)
            for key, n in due:
                assert isinstance(key, SensorId)  # this server subscribes sensors only
                sensor = key
                if sensor not in cache:
                    cache[sensor] = self._encode_latest(sensor, now)
                encoded = cache[sensor]
                if encoded is None:
                    continue
                data = encoded[1] if holds else encoded[0]
                parts.extend([data] * n)
                count += n
            if parts:
                conn.write_statuses(b"".join(parts), count)

    def _drop(self, conn: _Connection) -> None:
        """Drop a client whose buffer stayed full: close() still flushes the whole packets it was
        owed (so its stream never ends inside one); abort if it does not drain within as long."""
        conn.close()
        transport = conn.transport
        if transport is not None:
            asyncio.get_running_loop().call_later(self.drop_after_s, transport.abort)

    def _encode_latest(self, sensor: SensorId, now: float) -> tuple[bytes, bytes] | None:
        """(bytes for other clients, bytes for the controlling client), None if none/stale."""
        if sensor == SensorId.DIAGNOSTICS:
            diag = encode(self.robot.diagnostics())
            return diag, diag
        sample = self.robot.latest(sensor)
        if sample is None or now - sample.t_s > sample.max_age_s:
            return None
        status = sample.status
        if isinstance(status, GuidanceStatus):
            base = status.flags & ~GuidanceFlag.HOLDS_CONTROL
            other = encode(_with_flags(status, base))
            mine = encode(_with_flags(status, base | GuidanceFlag.HOLDS_CONTROL))
            return other, mine
        data = encode(status)
        return data, data


def _with_flags(s: GuidanceStatus, flags: int) -> GuidanceStatus:
    if s.flags == flags:
        return s
    return GuidanceStatus(s.mode, flags, s.segment_index, s.cross_track_m, s.distance_to_target_m)


def _sensor_check(sensor_id: int) -> ResponseCode:
    try:
        sensor = SensorId(sensor_id)
    except ValueError:
        return ResponseCode.UNKNOWN_SENSOR
    if sensor in NOT_IMPLEMENTED_SENSORS:
        return ResponseCode.NOT_SUPPORTED
    return ResponseCode.ACCEPTED


def _waypoints_response(
    header: int, req: GetWaypoints, points: Sequence[tuple[float, float]]
) -> GetWaypointsResponse:
    """The contract's from/to rules (1-based, inclusive; 0 = first / last)."""
    n = len(points)
    first = max(req.from_index, 1)
    last = n if req.to_index == 0 or req.to_index > n else req.to_index
    if n == 0 or first > n or (req.to_index != 0 and first > req.to_index):
        return GetWaypointsResponse(header, 0, 0, (), ResponseCode.ACCEPTED)
    last = min(last, first + MAX_WAYPOINTS_IN_RESPONSE - 1)
    chosen = tuple(points[first - 1 : last])
    return GetWaypointsResponse(
        header, first, last if last <= 255 else 0, chosen, ResponseCode.ACCEPTED
    )
