"""Framer + parsers: bytes in any chunking → sentences, bad sentences and text lines, counted."""

from __future__ import annotations

from dataclasses import dataclass

from altar.nmea.errors import NmeaError, UnsupportedSentence
from altar.nmea.framer import DEFAULT_MAX_LINE, Frame, FrameError, Framer, FramerEvent, TextLine
from altar.nmea.ohpr import DEFAULT_LAYOUT, OhprLayout
from altar.nmea.parse import parse_sentence
from altar.nmea.sentences import Sentence


@dataclass(frozen=True, slots=True)
class BadSentence:
    """A line that failed framing, checksum or parsing; `reason` says which."""

    reason: str
    line: bytes
    unsupported: bool = False  # well-formed, but of a type not parsed here


@dataclass(frozen=True, slots=True)
class DecoderCounts:
    """Running totals since the decoder was made."""

    sentences: int
    bad: int
    unsupported: int
    text_lines: int
    garbage_bytes: int


DecoderEvent = Sentence | BadSentence | TextLine


class NmeaDecoder:
    """`feed(bytes) -> [Sentence | BadSentence | TextLine]`, keeping counts. Sans-IO."""

    __slots__ = ("_bad", "_framer", "_sentences", "_text", "_unsupported", "layout")

    def __init__(
        self, ohpr_layout: OhprLayout = DEFAULT_LAYOUT, max_line: int = DEFAULT_MAX_LINE
    ) -> None:
        self.layout = ohpr_layout
        self._framer = Framer(max_line)
        self._sentences = self._bad = self._unsupported = self._text = 0

    def feed(self, data: bytes) -> list[DecoderEvent]:
        return self._convert(self._framer.feed(data))

    def flush(self) -> list[DecoderEvent]:
        """End of input: decode the unfinished line, if any."""
        return self._convert(self._framer.flush())

    @property
    def counts(self) -> DecoderCounts:
        return DecoderCounts(
            self._sentences, self._bad, self._unsupported, self._text, self._framer.garbage_bytes
        )

    def _convert(self, events: list[FramerEvent]) -> list[DecoderEvent]:
        out: list[DecoderEvent] = []
        for ev in events:
            if isinstance(ev, Frame):
                try:
                    out.append(parse_sentence(ev.data, self.layout))
                    self._sentences += 1
                except UnsupportedSentence as e:
                    self._unsupported += 1
                    out.append(BadSentence(str(e), ev.data, unsupported=True))
                except NmeaError as e:
                    self._bad += 1
                    out.append(BadSentence(str(e), ev.data))
            elif isinstance(ev, FrameError):
                self._bad += 1
                out.append(BadSentence(ev.reason, ev.data))
            else:
                self._text += 1
                out.append(ev)
        return out
