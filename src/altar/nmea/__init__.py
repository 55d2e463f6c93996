"""NMEA 0183, sans-IO: a push framer, checksums, typed sentences and their parsers.

`NmeaDecoder().feed(chunk)` turns bytes from a serial port into `Sentence` objects (PashrPos,
Gga, Rmc, Vtg, Hdt, Ohpr, PashrReply), `BadSentence` records and `TextLine`s; `parse_sentence`
parses one line. Nothing here reads a port or a clock.
"""

from altar.nmea.checksum import frame, ohpr_checksum, sentence_checksum, xor_checksum
from altar.nmea.decoder import BadSentence, DecoderCounts, DecoderEvent, NmeaDecoder
from altar.nmea.errors import NmeaError, UnsupportedSentence
from altar.nmea.framer import Frame, FrameError, Framer, TextLine
from altar.nmea.ohpr import DEFAULT_LAYOUT, FIELD_NAMES, OhprLayout, parse_ohpr
from altar.nmea.parse import parse_body, parse_sentence, split_checked
from altar.nmea.records import to_record
from altar.nmea.sentences import Fix, Gga, Hdt, Ohpr, PashrPos, PashrReply, Rmc, Sentence, Vtg

__all__ = [
    "DEFAULT_LAYOUT",
    "FIELD_NAMES",
    "BadSentence",
    "DecoderCounts",
    "DecoderEvent",
    "Fix",
    "Frame",
    "FrameError",
    "Framer",
    "Gga",
    "Hdt",
    "NmeaDecoder",
    "NmeaError",
    "Ohpr",
    "OhprLayout",
    "PashrPos",
    "PashrReply",
    "Rmc",
    "Sentence",
    "TextLine",
    "UnsupportedSentence",
    "Vtg",
    "frame",
    "ohpr_checksum",
    "parse_body",
    "parse_ohpr",
    "parse_sentence",
    "sentence_checksum",
    "split_checked",
    "to_record",
    "xor_checksum",
]
