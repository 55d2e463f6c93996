"""A pseudo-terminal a device emulator writes to, reachable through a stable symlink.

The emulator holds the master side; the serial driver opens the symlink (→ the slave) with
pyserial exactly as it would open /dev/ttyUSB0. `close()` is an unplug: the driver's reads
fail and the symlink disappears; `open()` again is a replug on a new pty, same symlink.
"""

from __future__ import annotations

import asyncio
import contextlib
import fcntl
import os
import struct
import termios
import time
import tty
from collections.abc import Callable
from pathlib import Path
from typing import Self


class PtyLink:
    """Master side of a raw pty + symlink; bytes the driver writes go to `on_input`."""

    def __init__(self, link_path: str | Path, on_input: Callable[[bytes], None]) -> None:
        self.link_path = Path(link_path)
        self._on_input = on_input
        self._master: int | None = None
        self._slave: int | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self.slave_name = ""
        self.dropped_bytes = 0  # written while nobody read (a real UART loses them too)
        #: When nothing written was read for this long (wall s), nobody is reading (a driver
        #: that died): what waits is thrown away, as a real port loses it, whereas a pty would
        #: keep kilobytes of stale sentences for the next reader.
        self.unread_timeout_s = 1.0
        self._unread_after_write = 0
        self._unread_since: float | None = None

    @property
    def is_open(self) -> bool:
        return self._master is not None

    def open(self) -> None:
        """Create the pty (raw mode), point the symlink at it, start reading commands."""
        if self._master is not None:
            return
        master, slave = os.openpty()
        tty.setraw(slave)  # no echo, no CR/LF translation: bytes pass unchanged
        os.set_blocking(master, False)
        self._master, self._slave = master, slave
        self.slave_name = os.ttyname(slave)
        tmp = self.link_path.with_name(self.link_path.name + f".{os.getpid()}.tmp")
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        os.symlink(self.slave_name, tmp)
        os.replace(tmp, self.link_path)  # atomic: the link never points nowhere mid-replug
        self._loop = asyncio.get_running_loop()
        self._loop.add_reader(master, self._readable)

    def close(self) -> None:
        """Unplug: stop reading, close both sides, remove the symlink if it is ours."""
        if self._master is None:
            return
        if self._loop is not None:
            self._loop.remove_reader(self._master)
        with contextlib.suppress(OSError):
            if os.readlink(self.link_path) == self.slave_name:
                self.link_path.unlink()
        for fd in (self._master, self._slave):
            if fd is not None:
                with contextlib.suppress(OSError):
                    os.close(fd)
        self._master = self._slave = None

    def write(self, data: bytes) -> None:
        """Write without blocking; what the pty cannot take is dropped and counted."""
        if self._master is None or not data:
            return
        self._drop_unread()
        try:
            n = os.write(self._master, data)
        except (BlockingIOError, InterruptedError):
            n = 0
        except OSError:
            n = 0
        self.dropped_bytes += len(data) - n
        self._unread_after_write = self._unread()

    def _unread(self) -> int:
        if self._slave is None:
            return 0
        try:
            raw = fcntl.ioctl(self._slave, termios.FIONREAD, b"\0\0\0\0")
        except OSError:
            return 0
        return int(struct.unpack("i", raw)[0])

    def _drop_unread(self) -> None:
        unread = self._unread()
        if not unread or unread < self._unread_after_write:  # the reader took some
            self._unread_since = None
            return
        now = time.monotonic()
        if self._unread_since is None:
            self._unread_since = now
        elif now - self._unread_since > self.unread_timeout_s and self._slave is not None:
            with contextlib.suppress(OSError):
                termios.tcflush(self._slave, termios.TCIFLUSH)
                self.dropped_bytes += unread
            self._unread_since = None

    def _readable(self) -> None:
        if self._master is None:
            return
        try:
            data = os.read(self._master, 4096)
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            return
        if data:
            self._on_input(data)


class PtyEmulator:
    """A serial device on a pty: answers what the host writes (`respond`) and, every `poll_s`,
    writes what it has produced since (`produce`). Subclasses are the device emulators."""

    task_name = "pty-emulator"

    def __init__(self, link_path: str | Path, poll_s: float = 0.005) -> None:
        self.link = PtyLink(link_path, self._on_input)
        self.poll_s = poll_s
        self._task: asyncio.Task[None] | None = None
        #: Fault switches (altar.sim.fault_injector): a silent device writes nothing (its
        #: output is lost, commands unanswered); `corrupt` replaces every write.
        self.muted = False
        self.corrupt: Callable[[bytes], bytes] | None = None

    def respond(self, data: bytes) -> bytes:
        """The device's answer to bytes the host wrote."""
        raise NotImplementedError

    def produce(self) -> bytes:
        """What the device outputs now (polled even while unplugged: that output is lost)."""
        raise NotImplementedError

    @property
    def link_path(self) -> Path:
        return self.link.link_path

    async def start(self) -> None:
        self.link.open()
        if self._task is None:
            self._task = asyncio.create_task(self._run(), name=self.task_name)

    async def stop(self) -> None:
        if self._task is not None:
            self._task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._task
            self._task = None
        self.link.close()

    async def __aenter__(self) -> Self:
        await self.start()
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.stop()

    def unplug(self) -> None:
        """The USB cable is pulled: the pty and its symlink vanish."""
        self.link.close()

    def replug(self) -> None:
        """Plugged back in: a new pty behind the same symlink."""
        self.link.open()

    def _on_input(self, data: bytes) -> None:
        self._write(self.respond(data))

    def _write(self, data: bytes) -> None:
        if not data or self.muted or not self.link.is_open:
            return
        self.link.write(data if self.corrupt is None else self.corrupt(data))

    async def _run(self) -> None:
        while True:
            self._write(self.produce())
            await asyncio.sleep(self.poll_s)
