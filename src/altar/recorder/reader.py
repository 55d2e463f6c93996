"""Reading a recording back: one pass of `mcap`'s streaming reader, tolerant of a cut-off end.

A run killed with SIGKILL leaves a file without its summary and perhaps half a chunk: every
complete chunk before that is read, and `RunLog.truncated` says the rest was lost.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mcap.exceptions import McapError
from mcap.records import Attachment, Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader


class LogError(Exception):
    """Not a readable recording (one line, names the file)."""


@dataclass(frozen=True, slots=True)
class LogMessage:
    topic: str
    schema_name: str
    log_time_ns: int
    data: bytes

    def json(self) -> Any:
        return json.loads(self.data)


@dataclass(slots=True)
class RunLog:
    paths: list[Path]
    messages: list[LogMessage] = field(default_factory=list)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    attachments: dict[str, bytes] = field(default_factory=dict)
    truncated: bool = False

    def topic(self, name: str) -> Iterator[Any]:
        """Decoded JSON messages of one topic, in file order."""
        for m in self.messages:
            if m.topic == name:
                yield m.json()

    def meta(self, name: str) -> dict[str, Any]:
        """A metadata record with its JSON values decoded (plain strings kept)."""
        out: dict[str, Any] = {}
        for k, v in self.metadata.get(name, {}).items():
            try:
                out[k] = json.loads(v)
            except ValueError:
                out[k] = v
        return out

    @property
    def counts(self) -> dict[str, int]:
        c: dict[str, int] = {}
        for m in self.messages:
            c[m.topic] = c.get(m.topic, 0) + 1
        return c

    @property
    def schema_names(self) -> dict[str, str]:
        return {m.topic: m.schema_name for m in self.messages}


def read_log(paths: Path | Iterable[Path]) -> RunLog:
    """Read one recording, or several (a rotated run, in order) as one."""
    files = [paths] if isinstance(paths, Path) else list(paths)
    log = RunLog(files)
    for path in files:
        _read_one(path, log)
    return log


def _read_one(path: Path, log: RunLog) -> None:
    try:
        stream = open(path, "rb")  # noqa: SIM115 — closed below
    except OSError as e:
        raise LogError(f"{path}: {e.strerror or e}") from None
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    seen_header = False
    with stream:
        reader = StreamReader(stream, skip_magic=False)
        try:
            for record in reader.records:
                seen_header = True
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    chan = channels.get(record.channel_id)
                    if chan is None:
                        continue
                    schema = schemas.get(chan.schema_id)
                    log.messages.append(
                        LogMessage(
                            chan.topic,
                            schema.name if schema is not None else "",
                            record.log_time,
                            record.data,
                        )
                    )
                elif isinstance(record, Metadata):
                    log.metadata.setdefault(record.name, dict(record.metadata))
                elif isinstance(record, Attachment):
                    log.attachments.setdefault(record.name, record.data)
        except (McapError, EOFError, ValueError, OSError) as e:
            if not seen_header:
                raise LogError(f"{path}: not an MCAP file ({e})") from None
            log.truncated = True
