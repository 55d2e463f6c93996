"""Push framer: bytes in any chunking → complete candidate sentences.

Copes with what serial links deliver: partial reads, CR LF / CR-only / LF-only endings (the
MB100 and OS5000 drivers of the original robot split on CR and skip to `$`), leading garbage,
NUL bytes (USB-serial adapters emit them on open) and over-long lines (the buffer is bounded).
Sans-IO: no reads, no clocks; the caller feeds bytes and gets events back.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

#: Longest line kept, in bytes. NMEA says 82, but POS is ~120 and the OS5000 10-field OHPR ~80.
DEFAULT_MAX_LINE = 256

_TOKENS = re.compile(rb"([\r\n]+|\$)")
_BLANK = b" \t"


@dataclass(frozen=True, slots=True)
class Frame:
    """A complete line that starts with `$` (terminator and trailing blanks removed)."""

    data: bytes


@dataclass(frozen=True, slots=True)
class TextLine:
    """A complete line with no `$`: device dialogue (OS5000 `CMD:X`), bare CSV, or noise."""

    data: bytes


@dataclass(frozen=True, slots=True)
class FrameError:
    """Bytes that cannot be a sentence: truncated by a new `$`, or longer than the bound."""

    reason: str
    data: bytes


FramerEvent = Frame | TextLine | FrameError


class Framer:
    """`feed(bytes) -> events`; the pending segment never exceeds `max_line` bytes.

    The events do not depend on how the bytes were chunked: feeding a stream whole or byte by
    byte (then `flush()`) gives the same list. A line is cut at every `$`: text before the
    first `$` is garbage (counted), a `$` piece cut short by another `$` is a FrameError.
    """

    __slots__ = ("_buf", "_discarding", "_piece", "garbage_bytes", "max_line")

    def __init__(self, max_line: int = DEFAULT_MAX_LINE) -> None:
        if max_line < 16:
            raise ValueError(f"max_line must be at least 16 bytes, got {max_line}")
        self.max_line = max_line
        self._buf = bytearray()
        self._piece = False  # the buffer holds a `$` piece (else: text at the start of a line)
        self._discarding = False  # inside an over-long segment, dropping bytes
        #: Bytes dropped outside sentences: NULs, text before a `$` on the same line, and
        #: over-long segments.
        self.garbage_bytes = 0

    @property
    def pending(self) -> int:
        """Bytes of the unfinished segment held in the buffer."""
        return len(self._buf)

    def feed(self, data: bytes) -> list[FramerEvent]:
        """Add bytes; return the events of every segment they complete, in order."""
        if b"\0" in data:
            clean = data.replace(b"\0", b"")
            self.garbage_bytes += len(data) - len(clean)
            data = clean
        events: list[FramerEvent] = []
        tokens = _TOKENS.split(data)
        # split() alternates text, delimiter, text, …: even indexes are text.
        for i, token in enumerate(tokens):
            if i % 2 == 0:
                if token:
                    self._text(token, events)
            elif token == b"$":
                self._dollar(events)
            else:
                self._end_line(events)
        return events

    def flush(self) -> list[FramerEvent]:
        """End of input: the unfinished segment, if any, is taken as a complete line."""
        events: list[FramerEvent] = []
        self._end_line(events)
        return events

    def _text(self, token: bytes, events: list[FramerEvent]) -> None:
        if self._discarding:
            self.garbage_bytes += len(token)
            return
        buf = self._buf
        buf += token
        if len(buf) > self.max_line:
            cut = bytes(buf[: min(80, self.max_line)])
            self.garbage_bytes += len(buf)
            events.append(FrameError(f"line longer than {self.max_line} bytes", cut))
            self._buf = bytearray()
            self._discarding = True

    def _dollar(self, events: list[FramerEvent]) -> None:
        if self._discarding:
            self._discarding = False
        elif self._piece:
            events.append(
                FrameError(
                    "truncated: a new '$' began before the line ended",
                    bytes(self._buf).rstrip(_BLANK),
                )
            )
        else:
            self.garbage_bytes += len(bytes(self._buf).strip(_BLANK))
        self._buf = bytearray(b"$")
        self._piece = True

    def _end_line(self, events: list[FramerEvent]) -> None:
        if self._discarding:
            self._discarding = False
        elif self._piece:
            events.append(Frame(bytes(self._buf).rstrip(_BLANK)))
        else:
            text = bytes(self._buf).strip(_BLANK)
            if text:
                events.append(TextLine(text))
        self._buf = bytearray()
        self._piece = False
