"""The MCC server's TLS front door: plain-TCP clients are told at once, and refusals are logged.

asyncio's own TLS server (`create_server(ssl=...)`) waits for a ClientHello until the handshake
timeout. A plain MCC client's first request (Get mode, 2 bytes) is not even a TLS record header
(5 bytes), so such a client hung for the full 10 s and then only heard that the connection
closed; the robot logged nothing. Here the server accepts plain TCP and peeks at the first byte
without consuming it:

- 0x16, a TLS handshake record: `loop.start_tls` upgrades the connection and the MCC protocol
  gets the TLS transport; a failed handshake is logged with its reason;
- anything else: the refusal is logged and the client gets one TLS alert record (fatal,
  unexpected_message) before the close. No byte of the MCC protocol goes back, and a client
  that knows the protocol can tell from the record that the port speaks TLS
  (`looks_like_tls`).
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import socket
import ssl
from collections.abc import Callable

log = logging.getLogger("altar.server")

#: TLS record content type of a handshake (a ClientHello starts with it).
TLS_HANDSHAKE = 0x16
#: A fatal unexpected_message alert, TLS 1.2 record version (RFC 8446 §6: what a TLS peer
#: answers to bytes that are no TLS).
TLS_ALERT_UNEXPECTED_MESSAGE = bytes([0x15, 0x03, 0x03, 0x00, 0x02, 0x02, 0x0A])


def looks_like_tls(data: bytes) -> bool:
    """True if `data` starts like a TLS record (alert, handshake or application data, version
    3.x): what a TLS server sends, and never the start of an MCC protocol answer to a client
    whose first request header is 0x01 (protocol.md: robot packets start 0x00, 0x01–0xFE
    echoing a request, or 0xFF)."""
    return len(data) >= 2 and data[0] in (0x15, 0x16, 0x17) and data[1] == 0x03


def peer_text(transport: asyncio.BaseTransport) -> str:
    peer = transport.get_extra_info("peername")
    return f"{peer[0]}:{peer[1]}" if peer else "?"


class _Held(asyncio.Protocol):
    """Holds what arrives between the end of the handshake and the MCC protocol taking over."""

    def __init__(self) -> None:
        self.data: list[bytes] = []
        self.lost = False

    def data_received(self, data: bytes) -> None:
        self.data.append(data)

    def connection_lost(self, exc: Exception | None) -> None:
        self.lost = True


class TlsGate(asyncio.Protocol):
    """The protocol of a freshly accepted TCP connection on a TLS port (see the module doc).

    `attach(protocol)` is called with the TLS transport once the handshake is done; `make`
    builds the MCC protocol."""

    def __init__(
        self,
        context: ssl.SSLContext,
        handshake_timeout_s: float,
        make: Callable[[], asyncio.Protocol],
        tasks: set[asyncio.Task[None]],
    ) -> None:
        self.context = context
        self.handshake_timeout_s = handshake_timeout_s
        self.make = make
        self.tasks = tasks

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        assert isinstance(transport, asyncio.Transport)
        # Before the transport starts reading (it does so right after this call): the first
        # bytes stay in the socket for the peek and for the TLS layer.
        transport.pause_reading()
        task = asyncio.get_running_loop().create_task(self._open(transport))
        self.tasks.add(task)
        task.add_done_callback(self.tasks.discard)

    async def _open(self, transport: asyncio.Transport) -> None:
        try:
            await self._admit(transport)
        except asyncio.CancelledError:  # the server closes: so does the half-open connection
            transport.abort()
            raise
        except Exception as e:  # one odd connection must not go unreported, nor kill the rest
            log.warning("could not open the connection from %s: %r", peer_text(transport), e)
            transport.abort()

    async def _admit(self, transport: asyncio.Transport) -> None:
        peer = peer_text(transport)
        try:
            first = await _peek(transport, self.handshake_timeout_s)
        except (TimeoutError, OSError):
            transport.abort()
            return
        if not first:  # connected and left (a port check): nothing to refuse
            log.debug("%s closed without sending a byte", peer)
            transport.close()
            return
        if first != bytes([TLS_HANDSHAKE]):
            log.warning(
                "refused a plain TCP client from %s on the TLS port (first byte 0x%02X): this "
                "robot serves mutual TLS only",
                peer,
                first[0],
            )
            transport.write(TLS_ALERT_UNEXPECTED_MESSAGE)
            transport.close()
            return
        loop = asyncio.get_running_loop()
        held = _Held()
        try:
            tls = await loop.start_tls(
                transport,
                held,
                self.context,
                server_side=True,
                ssl_handshake_timeout=self.handshake_timeout_s,
            )
        except (OSError, TimeoutError, ConnectionError) as e:  # ssl.SSLError is an OSError
            log.warning("TLS handshake with %s failed: %s", peer, _reason(e))
            transport.abort()
            return
        if tls is None:  # the peer left during the handshake
            transport.abort()
            return
        protocol = self.make()
        tls.set_protocol(protocol)
        protocol.connection_made(tls)
        if held.lost:
            protocol.connection_lost(None)
            return
        for data in held.data:
            protocol.data_received(data)


def _reason(e: BaseException) -> str:
    if isinstance(e, ssl.SSLError) and e.reason:
        return str(e.reason).replace("_", " ").lower()
    return str(e) or type(e).__name__


async def _peek(transport: asyncio.Transport, timeout_s: float) -> bytes:
    """The connection's first byte, left in the socket (b"" if the peer closed first)."""
    sock = transport.get_extra_info("socket")
    raw = sock.dup()  # a real socket on a duplicate descriptor: the transport's stays unread
    loop = asyncio.get_running_loop()
    try:
        readable: asyncio.Future[None] = loop.create_future()

        def ready() -> None:
            if not readable.done():
                readable.set_result(None)

        loop.add_reader(raw.fileno(), ready)
        try:
            await asyncio.wait_for(readable, timeout_s)
        finally:
            loop.remove_reader(raw.fileno())
        with contextlib.suppress(BlockingIOError):
            first: bytes = raw.recv(1, socket.MSG_PEEK)
            return first
        return b""
    finally:
        raw.close()
