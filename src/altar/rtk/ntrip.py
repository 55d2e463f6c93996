"""The NTRIP client (asyncio): RTCM from a caster's mountpoint to a callback, reconnecting with
backoff.

NTRIP 2 (HTTP/1.1, `Ntrip-Version: Ntrip/2.0`, chunked or plain body) and NTRIP 1 (`ICY 200 OK`)
answers are both understood. A 401 is reported as bad credentials (and retried at the longest
backoff: the caster will not change its mind soon); a sourcetable instead of data means the
mountpoint does not exist. The password is read from its file or variable at each connection and
never logged. The robot's position goes to the caster as GGA right after connecting and every
`gga_interval_s`.
"""

from __future__ import annotations

import asyncio
import base64
import contextlib
import logging
import time
from collections.abc import Callable
from dataclasses import dataclass

from altar.rtk.ntrip_config import NtripConfig, NtripSecretError

log = logging.getLogger(__name__)

CONNECT_TIMEOUT_S = 10.0
USER_AGENT = "NTRIP ALTAR/0.1"


class NtripError(Exception):
    """The caster refused or broke the stream (the text never holds the password)."""


class NtripUnauthorized(NtripError):
    pass


@dataclass(slots=True)
class NtripStats:
    connects: int = 0
    streams: int = 0
    failures: int = 0
    unauthorized: int = 0
    bytes: int = 0
    gga_sent: int = 0
    last_error: str = ""
    state: str = "idle"


class _Dechunker:
    """HTTP/1.1 chunked transfer decoding, incremental."""

    def __init__(self) -> None:
        self._buf = bytearray()
        self._left = 0  # bytes left in the current chunk (+2 for its CRLF once read)
        self._need_crlf = False
        self.done = False

    def feed(self, data: bytes) -> bytes:
        self._buf += data
        out = bytearray()
        while self._buf and not self.done:
            if self._need_crlf:
                if len(self._buf) < 2:
                    break
                del self._buf[:2]
                self._need_crlf = False
                continue
            if self._left == 0:
                end = self._buf.find(b"\r\n")
                if end < 0:
                    if len(self._buf) > 64:
                        raise NtripError("bad chunked encoding from the caster")
                    break
                size_text = bytes(self._buf[:end]).split(b";", 1)[0].strip()
                try:
                    size = int(size_text, 16)
                except ValueError:
                    raise NtripError("bad chunk size from the caster") from None
                del self._buf[: end + 2]
                if size == 0:
                    self.done = True
                    break
                self._left = size
                continue
            take = min(self._left, len(self._buf))
            out += self._buf[:take]
            del self._buf[:take]
            self._left -= take
            if self._left == 0:
                self._need_crlf = True
        return bytes(out)


class NtripClient:
    def __init__(
        self,
        config: NtripConfig,
        on_data: Callable[[bytes], object],
        gga: Callable[[], bytes | None] | None = None,
        *,
        monotonic: Callable[[], float] = time.monotonic,
    ) -> None:
        self.config = config
        self.on_data = on_data
        self.gga = gga
        self.monotonic = monotonic
        self.stats = NtripStats()
        self._task: asyncio.Task[None] | None = None
        self._stopping = False
        self._writer: asyncio.StreamWriter | None = None
        self._streamed = False

    def start(self) -> None:
        self._stopping = False
        self._task = asyncio.create_task(self.run(), name="ntrip")

    async def stop(self) -> None:
        self._stopping = True
        if self._writer is not None:
            self._writer.close()
        if self._task is not None:
            self._task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._task
            self._task = None
        self.stats.state = "stopped"

    async def run(self) -> None:
        c = self.config
        delay = c.backoff_initial_s
        where = f"{c.host}:{c.port}/{c.mountpoint.strip('/')}"
        while not self._stopping:
            self._streamed = False
            try:
                self.stats.state = "connecting"
                await self._session()
                raise NtripError("the caster closed the stream")
            except NtripUnauthorized as e:
                self.stats.unauthorized += 1
                self._failed(where, e)
                delay = c.backoff_max_s
            except (OSError, TimeoutError, NtripError, NtripSecretError) as e:
                self._failed(where, e)
                if self._streamed:
                    delay = c.backoff_initial_s  # it worked: start the backoff afresh
            finally:
                if self._writer is not None:
                    self._writer.close()
                    self._writer = None
            if self._stopping:
                break
            self.stats.state = "backoff"
            await asyncio.sleep(delay)
            delay = min(delay * 2.0, c.backoff_max_s)

    def _failed(self, where: str, e: BaseException) -> None:
        self.stats.failures += 1
        self.stats.last_error = str(e) or type(e).__name__
        log.warning("NTRIP %s: %s", where, self.stats.last_error)

    def _request(self) -> bytes:
        c = self.config
        lines = [
            f"GET /{c.mountpoint.strip('/')} HTTP/1.1",
            f"Host: {c.host}:{c.port}",
            "Ntrip-Version: Ntrip/2.0",
            f"User-Agent: {USER_AGENT}",
            "Connection: close",
        ]
        if c.user:
            token = base64.b64encode(f"{c.user}:{c.password()}".encode()).decode("ascii")
            lines.append(f"Authorization: Basic {token}")
        return ("\r\n".join(lines) + "\r\n\r\n").encode("utf-8")

    async def _session(self) -> None:
        """One connection, until it ends (sets `_streamed` once data came)."""
        c = self.config
        request = self._request()  # a missing password fails before connecting
        reader, writer = await asyncio.wait_for(
            asyncio.open_connection(c.host, c.port), CONNECT_TIMEOUT_S
        )
        self._writer = writer
        self.stats.connects += 1
        writer.write(request)
        await writer.drain()
        status = await self._line(reader)
        chunked = False
        if status.startswith("ICY 200"):
            pass  # NTRIP 1: the stream follows the blank line
        elif status.startswith("HTTP/1.") and status[9:12] == "200":
            sourcetable = False
            while True:
                header = await self._line(reader)
                if not header:
                    break
                name, _, value = header.partition(":")
                name, value = name.strip().lower(), value.strip().lower()
                if name == "content-type" and "sourcetable" in value:
                    sourcetable = True
                if name == "transfer-encoding" and "chunked" in value:
                    chunked = True
            if sourcetable:
                raise NtripError(f"mountpoint {c.mountpoint!r} is not on the caster")
        elif status.startswith("SOURCETABLE"):
            raise NtripError(f"mountpoint {c.mountpoint!r} is not on the caster")
        elif status[9:12] == "401":
            raise NtripUnauthorized("unauthorized: check ntrip user and password")
        else:
            raise NtripError(f"caster answered {status[:60]!r}")
        self.stats.streams += 1
        self.stats.state = "streaming"
        log.info("NTRIP streaming from %s:%d/%s", c.host, c.port, c.mountpoint.strip("/"))
        dechunk = _Dechunker() if chunked else None
        next_gga = self.monotonic()
        while True:
            if self.gga is not None and c.gga_interval_s > 0 and self.monotonic() >= next_gga:
                sentence = self.gga()
                if sentence is not None:
                    writer.write(sentence)
                    self.stats.gga_sent += 1
                next_gga = self.monotonic() + c.gga_interval_s
            data = await asyncio.wait_for(reader.read(4096), c.read_timeout_s)
            if not data:
                return
            if dechunk is not None:
                data = dechunk.feed(data)
                if dechunk.done:
                    return
            if status.startswith("ICY") and not self._streamed:
                data = data.removeprefix(b"\r\n")  # the blank line after ICY 200 OK
            if data:
                self._streamed = True
                self.stats.bytes += len(data)
                self.on_data(data)

    async def _line(self, reader: asyncio.StreamReader) -> str:
        raw = await asyncio.wait_for(reader.readline(), self.config.read_timeout_s)
        if not raw:
            raise NtripError("the caster closed the connection before answering")
        return raw.decode("latin-1").rstrip("\r\n")
