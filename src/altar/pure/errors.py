"""The one error a PURE decoder raises."""

from __future__ import annotations


class PureDecodeError(ValueError):
    """Bytes that are not a telegram this codec knows: wrong length, bad header, bad value.

    Every decoder in `altar.pure` raises this and only this for bad input, so a caller can count
    and drop a malformed datagram with a single `except`.
    """
