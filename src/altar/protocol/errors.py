"""The one error a decoder raises: bytes that are not a packet of the contract."""

from __future__ import annotations


class ProtocolError(ValueError):
    """Undecodable bytes. Names the offending byte and its offset in the whole stream.

    The offset counts every byte fed to the decoder since it was made, so feeding a stream whole or
    one byte at a time raises the same error (same offset, same byte, same reason).
    """

    def __init__(self, offset: int, byte: int, reason: str) -> None:
        self.offset = offset
        self.byte = byte
        self.reason = reason
        super().__init__(f"{reason}: byte 0x{byte:02X} at stream offset {offset}")

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, ProtocolError):
            return NotImplemented
        return (self.offset, self.byte, self.reason) == (other.offset, other.byte, other.reason)

    def __hash__(self) -> int:
        return hash((self.offset, self.byte, self.reason))
