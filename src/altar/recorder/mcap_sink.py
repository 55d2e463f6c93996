"""The MCAP file(s) a recording goes to: crash-safe chunks, a clean stop on a full disk, rotation.

- Chunks are closed (written, zstd-compressed, flushed to the OS) at least every
  `flush_period_s` of wall time, so after a SIGKILL `mcap`'s streaming reader reads everything
  up to that long before the kill (the file just lacks its summary section).
- Any write error (ENOSPC, EIO) stops the recording once: the file is abandoned where it is,
  `on_stop(reason)` is called, and every later write is a no-op — the robot keeps working.
- With `max_bytes`, a file that grew past it is finished and the next one opened; the file's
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

from mcap.writer import CompressionType, Writer

from altar.recorder.schemas import ChannelSpec

log = logging.getLogger(__name__)

Opener = Callable[[Path], IO[bytes]]


def open_file(path: Path) -> IO[bytes]:
    return open(path, "wb")


@dataclass(frozen=True, slots=True)
class Rotation:
    """Where rotated files go and how many are kept; `namer()` gives each new file's name."""

    directory: Path
    namer: Callable[[], str]
    max_bytes: int
    keep: int | None = None


class McapSink:
    def __init__(
        self,
        path: Path,
        *,
        rotation: Rotation | None = None,
        flush_period_s: float = 0.5,
        chunk_size: int = 512 * 1024,
        wall: Callable[[], float] = time.monotonic,
        opener: Opener = open_file,
        on_stop: Callable[[str], None] | None = None,
        profile: str = "altar",
    ) -> None:
        if not flush_period_s > 0:
            raise ValueError(f"flush_period_s {flush_period_s!r} must be > 0")
        self.rotation = rotation
        self.flush_period_s = flush_period_s
        self.chunk_size = chunk_size
        self._wall = wall
        self._opener = opener
        self.on_stop = on_stop
        self.profile = profile
        self.paths: list[Path] = []
        self.stopped: str | None = None
        self.messages = 0
        self._metadata: list[tuple[str, dict[str, str]]] = []
        self._attachments: list[tuple[str, str, bytes]] = []
        self._stream: IO[bytes] | None = None
        self._writer: Writer | None = None
        self._channels: dict[str, int] = {}
        self._schemas: dict[str, int] = {}
        self._last_flush = wall()
        self._current = path
        self._guard(lambda: self._open_file(path))

    # --- public API --------------------------------------------------------------------------
    @property
    def path(self) -> Path:
        return self.paths[-1]

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        self._metadata.append((name, data))
        if self._writer is not None:
            writer = self._writer
            self._guard(lambda: writer.add_metadata(name, data))

    def add_attachment(self, name: str, media_type: str, data: bytes) -> None:
        self._attachments.append((name, media_type, data))
        if self._writer is not None:
            writer = self._writer
            now = time.time_ns()
            self._guard(lambda: writer.add_attachment(now, now, name, media_type, data))

    def write(self, spec: ChannelSpec, log_time_ns: int, data: bytes) -> None:
        if self._writer is None:
            return
        self._guard(lambda: self._write(spec, log_time_ns, data))

    def tick(self) -> None:
        """Close the chunk if it is due (called each control cycle, even when nothing is new)."""
        if self._writer is not None and self._wall() - self._last_flush >= self.flush_period_s:
            self._guard(self._flush)

    def close(self) -> None:
        if self._writer is None:
            return
        self._guard(self._finish)
        self._writer = None

    # --- internals ---------------------------------------------------------------------------
    def _guard(self, action: Callable[[], Any]) -> None:
        try:
            action()
        except OSError as e:
            self._fail(f"{self._current}: {e.strerror or e}")

    def _fail(self, reason: str) -> None:
        self._writer = None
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
        self._stream = self._opener(path)
        self.paths.append(path)
        writer = Writer(self._stream, chunk_size=self.chunk_size, compression=CompressionType.ZSTD)
        writer.start(profile=self.profile, library="altar")
        self._writer = writer
        self._channels = {}
        self._schemas = {}
        now = time.time_ns()
        for name, data in self._metadata:
            writer.add_metadata(name, data)
        for name, media_type, blob in self._attachments:
            writer.add_attachment(now, now, name, media_type, blob)
        self._stream.flush()  # the header on disk at once: even an early crash leaves an MCAP
        self._prune()

    def _write(self, spec: ChannelSpec, log_time_ns: int, data: bytes) -> None:
        writer = self._writer
        assert writer is not None
        channel = self._channels.get(spec.topic)
        if channel is None:
            schema = self._schemas.get(spec.schema_name)
            if schema is None:
                schema = writer.register_schema(spec.schema_name, "jsonschema", spec.schema_bytes)
                self._schemas[spec.schema_name] = schema
            channel = writer.register_channel(spec.topic, "json", schema)
            self._channels[spec.topic] = channel
        writer.add_message(channel, log_time_ns, data, log_time_ns)
        self.messages += 1
        if self._wall() - self._last_flush >= self.flush_period_s:
            self._flush()

    def _flush(self) -> None:
        writer, stream = self._writer, self._stream
        assert writer is not None and stream is not None
        # Closes the chunk and flushes the stream to the OS.
        writer.flush()  # type: ignore[no-untyped-call]
        self._last_flush = self._wall()
        rot = self.rotation
        if rot is not None and stream.tell() >= rot.max_bytes:
            self._finish()
            self._open_file(rot.directory / rot.namer())

    def _finish(self) -> None:
        writer, stream = self._writer, self._stream
        if writer is not None:
            writer.finish()  # type: ignore[no-untyped-call]
        if stream is not None:
            stream.flush()
            with contextlib.suppress(OSError):
                os.fsync(stream.fileno())
            stream.close()
        self._stream = None

    def _prune(self) -> None:
        rot = self.rotation
        if rot is None or rot.keep is None:
            return
        files = sorted(rot.directory.glob("*.mcap"), key=lambda p: (p.stat().st_mtime, p.name))
        for old in files[: max(0, len(files) - rot.keep)]:
            if old != self.paths[-1]:
                with contextlib.suppress(OSError):
                    old.unlink()
