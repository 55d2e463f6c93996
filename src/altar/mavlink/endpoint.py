"""The MAVLink endpoint's asyncio shell: sockets, one pymavlink codec per link, the tick loop.

Each link has its own pymavlink `MAVLink` object (parser state, sequence numbers, signing link
id); all of them share one signing key, one timestamp and one table of incoming stream
timestamps, so a frame replayed on another link (or after a restart) is refused too. Frames
that do not decode — bad CRC, unknown id, unsigned or badly signed when signing is on — are
counted and dropped (pymavlink's robust parsing turns them into BAD_DATA, never exceptions).

URLs, pymavlink-style: `udpout:HOST:PORT` (send to a ground station listening there),
`udpin:HOST:PORT` (listen; every peer address is a link), `tcpin:HOST:PORT` (listen; every
connection is a link).
"""

from __future__ import annotations

import asyncio
import contextlib
import functools
import logging
import math
import time
from collections.abc import Callable, Hashable
from dataclasses import dataclass, field
from typing import Any

from pymavlink.dialects.v20 import common as mav

from altar.mavlink.base import Send
from altar.mavlink.config import MavlinkConfig, MavlinkUrl
from altar.mavlink.signing import SigningState, read_key, timestamp_now
from altar.mavlink.vehicle import MavlinkVehicle
from altar.protocol.codes import TICK_S

log = logging.getLogger(__name__)

#: A udpin peer that sent nothing for this long is forgotten (no more streams to it).
UDP_PEER_FORGET_S = 30.0
#: The signing state is saved this often (wall s) and at close.
SIGNING_SAVE_S = 5.0


@dataclass(slots=True)
class EndpointStats:
    frames_in: int = 0
    frames_out: int = 0
    bytes_in: int = 0
    bytes_out: int = 0
    #: Unsigned, badly signed or replayed frames while signing is on: ignored.
    signature_rejected: int = 0
    #: Frames that did not decode (CRC, length, unknown message, garbage).
    bad_frames: int = 0
    per_message_out: dict[str, int] = field(default_factory=dict)


@dataclass(slots=True)
class _Link:
    key: Hashable
    codec: Any
    write: Callable[[bytes], None]
    last_rx_wall_s: float
    forgettable: bool = False
    closer: Callable[[], None] | None = None
    #: UDP: every datagram holds whole frames, so bytes left over are dropped, never kept to
    #: swallow the next datagram (TCP is a stream: its parser state carries over).
    datagram: bool = True


class _Udp(asyncio.DatagramProtocol):
    def __init__(self, endpoint: MavlinkEndpoint, url: MavlinkUrl) -> None:
        self.endpoint = endpoint
        self.url = url
        self.transport: asyncio.DatagramTransport | None = None

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        self.transport = transport  # type: ignore[assignment]  # a datagram transport

    def datagram_received(self, data: bytes, addr: tuple[str | Any, int]) -> None:
        self.endpoint._datagram(self, data, addr)

    def error_received(self, exc: Exception) -> None:
        # e.g. ECONNREFUSED from a udpout peer not listening yet: it may come later.
        log.debug("MAVLink %s: %s", self.url, exc)


class MavlinkEndpoint:
    """Serves one `MavlinkVehicle` on every configured URL. `await start()`, `await close()`."""

    def __init__(
        self,
        vehicle: MavlinkVehicle,
        config: MavlinkConfig,
        *,
        clock: Callable[[], float],
        time_scale: float = 1.0,
        wall: Callable[[], float] = time.monotonic,
        unix_time: Callable[[], float] = time.time,
        key: bytes | None = None,
    ) -> None:
        if not (time_scale > 0 and math.isfinite(time_scale)):
            raise ValueError(f"time_scale must be positive and finite, got {time_scale!r}")
        self.vehicle = vehicle
        self.config = config
        self.clock = clock
        self.time_scale = time_scale
        self.wall = wall
        self.unix_time = unix_time
        if key is None and config.signing_key_file is not None:
            key = read_key(config.signing_key_file)
        self.key = key
        self.signing = SigningState.load(config.state_dir) if key is not None else None
        self.stats = EndpointStats()
        self._links: dict[Hashable, _Link] = {}
        self._udp: list[_Udp] = []
        self._tcp: list[asyncio.Server] = []
        self._task: asyncio.Task[None] | None = None
        self._t0 = 0.0
        self.tick = 0
        self._next_link_id = 0
        self._last_save_wall = 0.0
        #: Bound addresses, in URL order (port 0 resolved): for tests and the startup line.
        self.addresses: list[tuple[str, str, int]] = []

    # --- lifecycle ------------------------------------------------------------------------
    async def start(self) -> None:
        loop = asyncio.get_running_loop()
        self._t0 = self.clock()
        wall = self.wall()
        for url in self.config.urls:
            if url.kind == "tcpin":
                server = await asyncio.start_server(
                    functools.partial(self._tcp_client, url), url.host, url.port
                )
                self._tcp.append(server)
                port = server.sockets[0].getsockname()[1]
                self.addresses.append((url.kind, url.host, port))
                continue
            if url.kind == "udpin":
                transport, proto = await loop.create_datagram_endpoint(
                    functools.partial(_Udp, self, url), local_addr=(url.host, url.port)
                )
            else:
                transport, proto = await loop.create_datagram_endpoint(
                    functools.partial(_Udp, self, url), remote_addr=(url.host, url.port)
                )
            proto.transport = transport
            self._udp.append(proto)
            sock = transport.get_extra_info("sockname")
            self.addresses.append((url.kind, url.host, sock[1]))
            if url.kind == "udpout":
                self._add_link(("udpout", str(url)), transport.sendto, wall)
        self._task = asyncio.create_task(self._loop(), name="mavlink")

    async def close(self) -> None:
        if self._task is not None:
            self._task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._task
            self._task = None
        self._save_signing()
        for link in list(self._links.values()):
            if link.closer is not None:
                link.closer()
        for proto in self._udp:
            if proto.transport is not None:
                proto.transport.close()
        for server in self._tcp:
            server.close()
            await server.wait_closed()
        self._udp.clear()
        self._tcp.clear()

    # --- links ----------------------------------------------------------------------------
    def _codec(self) -> Any:
        codec = mav.MAVLink(None, srcSystem=self.vehicle.sysid, srcComponent=self.vehicle.compid)
        codec.robust_parsing = True
        if self.key is not None and self.signing is not None:
            s = codec.signing
            s.secret_key = self.key
            s.sign_outgoing = True
            s.link_id = self._next_link_id & 0xFF
            s.timestamp = max(self.signing.timestamp, timestamp_now(self.unix_time()))
            # One table for every link: a replay is refused whatever address it comes from.
            s.stream_timestamps = self.signing.streams
        self._next_link_id += 1
        return codec

    def _add_link(
        self,
        key: Hashable,
        write: Callable[[bytes], None],
        wall: float,
        *,
        forgettable: bool = False,
        closer: Callable[[], None] | None = None,
        datagram: bool = True,
    ) -> _Link:
        link = _Link(key, self._codec(), write, wall, forgettable, closer, datagram)
        self._links[key] = link
        self.vehicle.add_link(key, self.tick, wall)
        log.info("MAVLink link %s", key)
        return link

    def _drop_link(self, key: Hashable) -> None:
        if self._links.pop(key, None) is not None:
            self.vehicle.remove_link(key)
            log.info("MAVLink link %s gone", key)

    def link_keys(self) -> list[Hashable]:
        return list(self._links)

    # --- input ----------------------------------------------------------------------------
    def _datagram(self, proto: _Udp, data: bytes, addr: tuple[Any, int]) -> None:
        url = proto.url
        wall = self.wall()
        if url.kind == "udpout":
            key: Hashable = ("udpout", str(url))
            link = self._links.get(key)
        else:
            key = ("udpin", str(url), addr[0], addr[1])
            link = self._links.get(key)
            if link is None:
                transport = proto.transport
                assert transport is not None
                link = self._add_link(key, _sender(transport, addr), wall, forgettable=True)
        if link is None:
            return
        self._feed(link, data, wall)

    async def _tcp_client(
        self, url: MavlinkUrl, reader: asyncio.StreamReader, writer: asyncio.StreamWriter
    ) -> None:
        peer = writer.get_extra_info("peername")
        key = ("tcpin", str(url), str(peer[0]), int(peer[1]))
        link = self._add_link(key, writer.write, self.wall(), closer=writer.close, datagram=False)
        try:
            while True:
                data = await reader.read(4096)
                if not data:
                    break
                self._feed(link, data, self.wall())
        except (ConnectionError, OSError):
            pass
        finally:
            self._drop_link(key)
            writer.close()

    def _feed(self, link: _Link, data: bytes, wall: float) -> None:
        link.last_rx_wall_s = wall
        self.stats.bytes_in += len(data)
        codec = link.codec
        try:
            msgs = codec.parse_buffer(data) or []
        except Exception as e:  # robust parsing should not raise; a codec bug must not kill us
            self.stats.bad_frames += 1
            log.debug("MAVLink parse error on %s: %r", link.key, e)
            msgs = []
        if link.datagram and codec.buf_len() > 0:
            # A truncated frame at the end of a datagram: drop it (pymavlink's parser state).
            self.stats.bad_frames += 1
            codec.buf = bytearray()
            codec.buf_index = 0
            codec.expected_length = mav.HEADER_LEN_V1 + 2
        t_s = self.clock()
        for msg in msgs:
            kind = msg.get_type()
            if kind.startswith("UNKNOWN_"):
                # an id outside the dialect: its CRC (and signature) cannot be checked
                self.stats.bad_frames += 1
                continue
            if kind == "BAD_DATA":
                if "signature" in str(getattr(msg, "reason", "")).lower():
                    self.stats.signature_rejected += 1
                else:
                    self.stats.bad_frames += 1
                continue
            self.stats.frames_in += 1
            try:
                sends = self.vehicle.receive(link.key, msg, self.tick, wall, t_s)
            except Exception as e:  # one odd message must not silence the endpoint
                self.stats.bad_frames += 1
                log.warning("MAVLink %s from %s failed: %r", msg.get_type(), link.key, e)
                continue
            self._send(sends)

    # --- output ---------------------------------------------------------------------------
    def _send(self, sends: list[Send]) -> None:
        for s in sends:
            link = self._links.get(s.link)
            if link is None:
                continue
            codec = link.codec
            data = s.msg.pack(codec)
            codec.seq = (codec.seq + 1) % 256
            try:
                link.write(data)
            except (OSError, RuntimeError) as e:
                log.debug("MAVLink write to %s failed: %s", link.key, e)
                continue
            self.stats.frames_out += 1
            self.stats.bytes_out += len(data)
            name = s.msg.get_type()
            self.stats.per_message_out[name] = self.stats.per_message_out.get(name, 0) + 1

    def send_system_error(self, code: int, name: str) -> None:
        self._send(self.vehicle.system_error(code, name))

    def _save_signing(self) -> None:
        if self.signing is None:
            return
        stamps = [link.codec.signing.timestamp for link in self._links.values()]
        self.signing.timestamp = max([self.signing.timestamp, *stamps])
        try:
            self.signing.save(self.config.state_dir)
        except OSError as e:
            log.warning("MAVLink signing state not saved: %s", e)

    async def _loop(self) -> None:
        wall_period = max(TICK_S / self.time_scale, 0.005)
        while True:
            now = self.clock()
            tick = int((now - self._t0) / TICK_S)
            if tick > self.tick:
                self.tick = tick
                wall = self.wall()
                try:
                    self._send(self.vehicle.tick(tick, wall, now))
                    for key, link in list(self._links.items()):
                        if link.forgettable and wall - link.last_rx_wall_s > UDP_PEER_FORGET_S:
                            self._drop_link(key)
                    if wall - self._last_save_wall >= SIGNING_SAVE_S:
                        self._last_save_wall = wall
                        self._save_signing()
                except Exception as e:  # a robot bug must not silence every ground station
                    log.error("MAVLink tick failed: %r", e)
            await asyncio.sleep(wall_period)


def _sender(transport: asyncio.DatagramTransport, addr: tuple[Any, int]) -> Callable[[bytes], None]:
    def send(data: bytes) -> None:
        transport.sendto(data, addr)

    return send
