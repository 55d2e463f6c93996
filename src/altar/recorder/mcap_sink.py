"""The MCAP file(s) a recording goes to: crash-safe chunks, a clean stop on a full disk, rotation.

Written with foxglove-sdk's MCAP writer (Rust: about 1.6 µs a message against about 10 µs for the
pure-Python `mcap` writer, and the recorder runs inside the 20 Hz control loop), on the
recording's `foxglove.Context`, so the same `Channel.log` also feeds the live view.

- Chunks are closed (written, zstd-compressed, flushed to the OS) at least every
  `flush_period_s` of wall time (`tick()`, called each control cycle), so after a SIGKILL
  `mcap`'s streaming reader reads everything up to that long before the kill (the file just
  lacks its summary section).
- A write error (ENOSPC, EIO) stops the recording once: the writer is dropped, `on_stop(reason)`
  is called, and later writes go nowhere — the robot keeps working.
- With `rotation`, a file that grew past `max_bytes` is finished and the next one opened; the
  metadata and attachments (the configuration) are repeated in each, and `keep` bounds how many
  recordings stay in the directory (oldest removed first).
"""

from __future__ import annotations

import contextlib
import logging
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import foxglove
from foxglove import Channel, Context, Schema
from foxglove.mcap import MCAPWriteOptions

from altar.recorder.schemas import ChannelSpec

log = logging.getLogger(__name__)

#: zstd level of the chunks (see `_open_file`).
ZSTD_LEVEL = 1

#: Opens the file a writer writes to. Default: foxglove-sdk opens the path itself (fastest);
#: tests inject file objects that fail like a full disk.
Opener = Callable[[Path], IO[bytes]]


@dataclass(frozen=True, slots=True)
class Rotation:
    """Where rotated files go and how many are kept; `namer()` gives each new file's name."""

    directory: Path
    namer: Callable[[], str]
    max_bytes: int
    keep: int | None = None


class Channels:
    """The recording's channels on one foxglove-sdk context, created on first use."""

    def __init__(self, context: Context) -> None:
        self.context = context
        self._channels: dict[str, Channel] = {}

    def log(self, spec: ChannelSpec, log_time_ns: int, data: bytes) -> None:
        channel = self._channels.get(spec.topic)
        if channel is None:
            channel = Channel(
                spec.topic,
                schema=Schema(name=spec.schema_name, encoding="jsonschema", data=spec.schema_bytes),
                message_encoding="json",
                context=self.context,
            )
            self._channels[spec.topic] = channel
        # `Channel.log` re-checks the encoding and the type on every call; the bytes are ready,
        # so they go straight to the compiled channel (the recorder's budget is per cycle).
        channel.base.log(data, log_time_ns, None)


class McapSink:
    """One MCAP file at a time on `context` (its own when none is given)."""

    def __init__(
        self,
        path: Path,
        *,
        context: Context | None = None,
        rotation: Rotation | None = None,
        flush_period_s: float = 0.5,
        wall: Callable[[], float] = time.monotonic,
        opener: Opener | None = None,
        on_stop: Callable[[str], None] | None = None,
        profile: str = "altar",
    ) -> None:
        if not flush_period_s > 0:
            raise ValueError(f"flush_period_s {flush_period_s!r} must be > 0")
        self.context = context if context is not None else Context()
        self.channels = Channels(self.context) if context is None else None
        self.rotation = rotation
        self.flush_period_s = flush_period_s
        self._wall = wall
        self._opener = opener
        self.on_stop = on_stop
        self.profile = profile
        self.paths: list[Path] = []
        self.stopped: str | None = None
        self._metadata: list[tuple[str, dict[str, str]]] = []
        self._attachments: list[tuple[str, str, bytes]] = []
        self._writer: Any = None  # foxglove.mcap.MCAPWriter
        self._stream: IO[bytes] | None = None
        self._current = path
        self._last_flush = wall()
        self._guard(lambda: self._open_file(path))

    # --- public API --------------------------------------------------------------------------
    @property
    def path(self) -> Path:
        return self.paths[-1]

    def write(self, spec: ChannelSpec, log_time_ns: int, data: bytes) -> None:
        """Log one message. A sink sharing the recorder's context gets its messages from
        `Channel.log` directly, so only a standalone sink (own context) logs here."""
        if self.channels is not None:
            self.channels.log(spec, log_time_ns, data)

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        self._metadata.append((name, data))
        writer = self._writer
        if writer is not None:
            self._guard(lambda: writer.write_metadata(name, data))

    def add_attachment(self, name: str, media_type: str, data: bytes) -> None:
        self._attachments.append((name, media_type, data))
        writer = self._writer
        if writer is not None:
            now = time.time_ns()
            self._guard(
                lambda: writer.attach(
                    log_time=now, create_time=now, name=name, media_type=media_type, data=data
                )
            )

    def due(self) -> bool:
        """A chunk is to be closed now (the recorder encodes what it queued first)."""
        return self._writer is not None and self._wall() - self._last_flush >= self.flush_period_s

    def tick(self) -> None:
        """Close the chunk if it is due (called each control cycle, even when nothing is new)."""
        if self.due():
            self._guard(self._flush)

    def close(self) -> None:
        if self._writer is None:
            return
        self._guard(self._finish)

    # --- internals ---------------------------------------------------------------------------
    def _guard(self, action: Callable[[], Any]) -> None:
        try:
            action()
        except (OSError, RuntimeError) as e:  # RuntimeError: FoxgloveError, an I/O error inside
            self._fail(f"{self._current}: {getattr(e, 'strerror', None) or e}")

    def _fail(self, reason: str) -> None:
        writer, self._writer = self._writer, None
        if writer is not None:
            with contextlib.suppress(Exception):
                writer.close()  # detaches it from the context; the file stays as it is
        if self._stream is not None:
            with contextlib.suppress(OSError, ValueError):
                self._stream.close()
            self._stream = None
        if self.stopped is None:
            self.stopped = reason
            log.debug("recorder stopped: %s", reason)  # the owner reports it
            if self.on_stop is not None:
                self.on_stop(reason)

    def _open_file(self, path: Path) -> None:
        self._current = path
        if self.rotation is not None:
            self.rotation.directory.mkdir(parents=True, exist_ok=True)
        # One chunk per flush (no size limit: flushes bound it), compressed on this thread: the
        # SDK's default zstd thread pool costs 5× more CPU for chunks of half a second. zstd
        # level 1 instead of the default 3: half the CPU per chunk for the same size (JSON of
        # half a second compresses as well either way; bench/bench_recorder.py measures both).
        options = MCAPWriteOptions(
            profile=self.profile,
            chunk_size=None,
            compression_threads=0,
            compression_level=ZSTD_LEVEL,
        )
        target: Any = path
        if self._opener is not None:
            self._stream = target = self._opener(path)
        elif path.exists():
            raise FileExistsError(f"{path} exists: a recording is never overwritten")
        self._writer = foxglove.open_mcap(target, context=self.context, writer_options=options)
        self.paths.append(path)
        now = time.time_ns()
        for name, data in self._metadata:
            self._writer.write_metadata(name, data)
        for name, media_type, blob in self._attachments:
            self._writer.attach(
                log_time=now, create_time=now, name=name, media_type=media_type, data=blob
            )
        self._writer.flush()  # the header on disk at once: even an early crash leaves an MCAP
        self._prune()

    def _flush(self) -> None:
        self._writer.flush()  # closes the chunk and flushes it to the OS
        self._last_flush = self._wall()
        rot = self.rotation
        if rot is not None and self._size() >= rot.max_bytes:
            self._finish()
            self._open_file(rot.directory / rot.namer())

    def _size(self) -> int:
        if self._stream is not None:
            return self._stream.tell()
        return self._current.stat().st_size

    def _finish(self) -> None:
        writer, self._writer = self._writer, None
        if writer is not None:
            writer.close()
        if self._stream is not None:
            self._stream.flush()
            with contextlib.suppress(OSError, ValueError):
                os.fsync(self._stream.fileno())
            self._stream.close()
            self._stream = None
        elif self.paths:
            with contextlib.suppress(OSError):
                fd = os.open(self._current, os.O_RDONLY)
                os.fsync(fd)
                os.close(fd)

    def _prune(self) -> None:
        rot = self.rotation
        if rot is None or rot.keep is None:
            return
        files = sorted(rot.directory.glob("*.mcap"), key=lambda p: (p.stat().st_mtime, p.name))
        for old in files[: max(0, len(files) - rot.keep)]:
            if old != self.paths[-1]:
                with contextlib.suppress(OSError):
                    old.unlink()
