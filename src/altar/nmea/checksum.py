"""NMEA checksums: XOR of the bytes between `$` and `*`, two hex digits.

The OS5000 `$OHPR` sentence uses its own rule (device note §7): the XOR stops before the
comma that precedes `*`. Both rules live here so emulators and parsers share them.
"""

from __future__ import annotations

from functools import reduce
from operator import xor


def xor_checksum(body: bytes) -> int:
    """XOR of every byte of `body` (the text strictly between `$` and `*`)."""
    return reduce(xor, body, 0)


def ohpr_checksum(body: bytes) -> int:
    """The OS5000 rule: XOR over `body` without its trailing comma."""
    return xor_checksum(body[:-1] if body.endswith(b",") else body)


def sentence_checksum(body: bytes) -> int:
    """The checksum a device writes for `body`: the OHPR rule for `OHPR `, else the standard."""
    return ohpr_checksum(body) if body.startswith(b"OHPR ") else xor_checksum(body)


def frame(body: str | bytes) -> bytes:
    """`$<body>*CC\\r\\n`: the exact bytes of a sentence, with the device's checksum rule."""
    raw = body.encode("ascii") if isinstance(body, str) else body
    return b"$" + raw + b"*%02X\r\n" % sentence_checksum(raw)
