"""Serial NMEA devices for asyncio: pyserial without blocking the loop, reopen after unplug.

`SerialPort` wraps a pyserial port opened with `timeout=0` and waits for data with
`loop.add_reader` on its file descriptor, so no thread and no blocking read. `NmeaSerialDevice`
is the common driver loop: open → configure (the device's own, query-first) → read, decode and
hand each sentence with its receive time (from the injected clock) to the listeners; count bad
sentences; flag staleness; on any port error close, wait, reopen and configure again.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from collections.abc import Callable
from dataclasses import dataclass

import serial

from altar.nmea import BadSentence, DecoderEvent, NmeaDecoder, OhprLayout, Sentence, TextLine

log = logging.getLogger(__name__)

Clock = Callable[[], float]


class PortGone(OSError):
    """The port failed or vanished (unplugged); the driver closes it and reopens."""


class SerialPort:
    """One pyserial port, read from asyncio without blocking."""

    def __init__(self, path: str, baudrate: int, clock: Clock) -> None:
        self.path = path
        self.baudrate = baudrate
        self.clock = clock
        self._ser: serial.Serial | None = None

    @property
    def is_open(self) -> bool:
        return self._ser is not None

    def open(self) -> None:
        try:
            self._ser = serial.Serial(self.path, self.baudrate, timeout=0, write_timeout=1.0)
        except (serial.SerialException, OSError, ValueError) as e:
            raise PortGone(f"cannot open {self.path}: {e}") from e

    def close(self) -> None:
        if self._ser is not None:
            with contextlib.suppress(Exception):
                self._ser.close()
            self._ser = None

    def set_baudrate(self, baudrate: int) -> None:
        self.baudrate = baudrate
        if self._ser is not None:
            self._ser.baudrate = baudrate

    def write(self, data: bytes) -> None:
        if self._ser is None:
            raise PortGone(f"{self.path} is not open")
        try:
            self._ser.write(data)
            self._ser.flush()
        except (serial.SerialException, OSError) as e:
            raise PortGone(f"write to {self.path} failed: {e}") from e

    async def read(self, timeout_s: float) -> tuple[bytes, float] | None:
        """Wait up to `timeout_s` for bytes; return them with the receive time, or None."""
        ser = self._ser
        if ser is None:
            raise PortGone(f"{self.path} is not open")
        try:
            data = ser.read(ser.in_waiting or 1)
        except (serial.SerialException, OSError, TypeError) as e:
            raise PortGone(f"read from {self.path} failed: {e}") from e
        if data:
            return data, self.clock()
        loop = asyncio.get_running_loop()
        ready: asyncio.Future[None] = loop.create_future()
        fd = ser.fileno()

        def wake() -> None:
            if not ready.done():
                ready.set_result(None)

        loop.add_reader(fd, wake)
        try:
            # Not asyncio.wait_for: on Python 3.11 it swallows a cancellation that arrives as
            # the bytes do, so a driver's stop() (SIGTERM) could wait forever on its task.
            async with asyncio.timeout(timeout_s):
                await ready
        except TimeoutError:
            return None
        finally:
            loop.remove_reader(fd)
        try:
            # Readable but empty raises in pyserial: the device went away.
            data = ser.read(ser.in_waiting or 1)
        except (serial.SerialException, OSError, TypeError) as e:
            raise PortGone(f"read from {self.path} failed: {e}") from e
        return (data, self.clock()) if data else None


@dataclass(frozen=True, slots=True)
class Received:
    """A sentence and the time (injected clock, s) its last byte was read."""

    t_rx_s: float
    sentence: Sentence


@dataclass(frozen=True, slots=True)
class DeviceStatus:
    """A snapshot for health reporting."""

    connected: bool
    stale: bool
    sentences: int
    bad_sentences: int
    unsupported: int
    text_lines: int
    opens: int
    last_rx_s: float | None
    config: str  # what configuration found or did, or why it failed


Listener = Callable[[Received], None]


class NmeaSerialDevice:
    """The common loop of the MB100 and OS5000 drivers. Subclasses override `configure`."""

    name = "nmea device"

    def __init__(
        self,
        path: str,
        baudrate: int,
        clock: Clock,
        *,
        ohpr_layout: OhprLayout | None = None,
        stale_after_s: float = 0.5,
        reopen_interval_s: float = 0.5,
        read_timeout_s: float = 0.1,
    ) -> None:
        if stale_after_s <= 0 or reopen_interval_s <= 0:
            raise ValueError("stale_after_s and reopen_interval_s must be positive")
        self.port = SerialPort(path, baudrate, clock)
        self.clock = clock
        self.layout = ohpr_layout or OhprLayout()
        self.stale_after_s = stale_after_s
        self.reopen_interval_s = reopen_interval_s
        self.read_timeout_s = read_timeout_s
        self._listeners: list[Listener] = []
        #: The flight recorder's hook: (time, "rx" or "tx", bytes) for every chunk either way.
        self.raw_tap: Callable[[float, str, bytes], None] | None = None
        self._decoder = NmeaDecoder(self.layout)
        self._totals = [0, 0, 0, 0]  # sentences, bad, unsupported, text over past decoders
        self._opens = 0
        self._last_rx: float | None = None
        self._config = "not configured"
        self._task: asyncio.Task[None] | None = None
        self._connected = asyncio.Event()
        self._configured = asyncio.Event()

    # ---- public API ----------------------------------------------------------------------
    def add_listener(self, listener: Listener) -> None:
        """`listener(Received)` is called for every good sentence, in arrival order."""
        self._listeners.append(listener)

    async def start(self) -> None:
        if self._task is None:
            self._task = asyncio.create_task(self._run(), name=f"{self.name} driver")

    async def stop(self) -> None:
        if self._task is not None:
            self._task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._task
            self._task = None
        self.port.close()
        self._connected.clear()

    async def __aenter__(self) -> NmeaSerialDevice:
        await self.start()
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.stop()

    async def wait_configured(self, timeout_s: float) -> bool:
        """Wait until the port is open and configuration has run (True) or time out."""
        try:
            await asyncio.wait_for(self._configured.wait(), timeout_s)
        except TimeoutError:
            return False
        return True

    def is_stale(self, now_s: float | None = None) -> bool:
        """No good sentence for `stale_after_s` (or never, or the port is closed)."""
        now = self.clock() if now_s is None else now_s
        return (
            not self._connected.is_set()
            or self._last_rx is None
            or now - self._last_rx > self.stale_after_s
        )

    @property
    def status(self) -> DeviceStatus:
        c = self._decoder.counts
        t = self._totals
        return DeviceStatus(
            connected=self._connected.is_set(),
            stale=self.is_stale(),
            sentences=t[0] + c.sentences,
            bad_sentences=t[1] + c.bad,
            unsupported=t[2] + c.unsupported,
            text_lines=t[3] + c.text_lines,
            opens=self._opens,
            last_rx_s=self._last_rx,
            config=self._config,
        )

    # ---- for subclasses ------------------------------------------------------------------
    async def configure(self) -> str:
        """Bring the device to the wanted settings; return a one-line report."""
        return "listen only"

    def send(self, data: bytes) -> None:
        log.debug("%s → %r", self.name, data)
        if self.raw_tap is not None:
            self.raw_tap(self.clock(), "tx", data)
        self.port.write(data)

    async def wait_for(
        self, match: Callable[[DecoderEvent], bool], timeout_s: float
    ) -> DecoderEvent | None:
        """Read (delivering sentences as usual) until an event matches, or None on timeout."""
        loop = asyncio.get_running_loop()
        deadline = loop.time() + timeout_s
        while True:
            left = deadline - loop.time()
            if left <= 0:
                return None
            for ev in await self._read_events(min(left, self.read_timeout_s)):
                if match(ev):
                    return ev

    async def collect(self, duration_s: float) -> list[tuple[float, DecoderEvent]]:
        """Read for `duration_s`; return every event with its receive time."""
        loop = asyncio.get_running_loop()
        deadline = loop.time() + duration_s
        out: list[tuple[float, DecoderEvent]] = []
        while (left := deadline - loop.time()) > 0:
            got = await self.port.read(min(left, self.read_timeout_s))
            if got is not None:
                out += [(got[1], ev) for ev in self._dispatch(*got)]
        return out

    # ---- the loop ------------------------------------------------------------------------
    async def _read_events(self, timeout_s: float) -> list[DecoderEvent]:
        got = await self.port.read(timeout_s)
        return [] if got is None else self._dispatch(*got)

    def _dispatch(self, data: bytes, t_rx: float) -> list[DecoderEvent]:
        if self.raw_tap is not None:
            self.raw_tap(t_rx, "rx", data)
        events = self._decoder.feed(data)
        for ev in events:
            if isinstance(ev, BadSentence):
                log.debug("%s bad sentence: %s: %r", self.name, ev.reason, ev.line)
            elif isinstance(ev, TextLine):
                continue
            else:
                self._last_rx = t_rx
                msg = Received(t_rx, ev)
                for listener in self._listeners:
                    listener(msg)
        return events

    async def _run(self) -> None:
        while True:
            try:
                self.port.open()
                self._opens += 1
                self._connected.set()
                # A partial line from before an unplug must not join the next one.
                c = self._decoder.counts
                for i, v in enumerate((c.sentences, c.bad, c.unsupported, c.text_lines)):
                    self._totals[i] += v
                self._decoder = NmeaDecoder(self.layout)
                try:
                    self._config = await self.configure()
                except TimeoutError as e:
                    self._config = f"configuration incomplete: {e}"
                log.info("%s on %s: %s", self.name, self.port.path, self._config)
                self._configured.set()
                while True:
                    await self._read_events(self.read_timeout_s)
            except PortGone as e:
                log.warning("%s: %s; reopening in %.1f s", self.name, e, self.reopen_interval_s)
                self.port.close()
                self._connected.clear()
                await asyncio.sleep(self.reopen_interval_s)
