"""GPS_RTCM_DATA reassembly, sans-IO (MAVLink common: at most 180 data bytes per message).

flags bit0: fragmented; bits 1–2: fragment id (0–3); bits 3–7: sequence id (0–31). An unfragmented
message is one whole RTCM message. Fragments of one sequence id arrive in order 0, 1, …; the
message is complete with a fragment shorter than 180 bytes, or with fragment 3 (4 × 180 = 720
bytes). A sequence id that changes mid-message, or a fragment out of order, drops the partial
message (counted); the RTCM framer's CRC check catches anything still wrong.
"""

from __future__ import annotations

MAX_FRAGMENT_BYTES = 180
MAX_FRAGMENTS = 4


class RtcmReassembler:
    def __init__(self) -> None:
        self._seq: int | None = None
        self._next_fragment = 0
        self._parts: list[bytes] = []
        self.messages = 0
        self.dropped = 0

    def feed(self, flags: int, data: bytes) -> bytes | None:
        """One GPS_RTCM_DATA (flags, the first `len` bytes of data) → a whole message or None."""
        data = bytes(data[:MAX_FRAGMENT_BYTES])
        if not flags & 0x01:
            if self._parts:
                self.dropped += 1
            self._reset()
            self.messages += 1
            return data
        fragment = (flags >> 1) & 0x03
        seq = (flags >> 3) & 0x1F
        if self._parts and (seq != self._seq or fragment != self._next_fragment):
            self.dropped += 1
            self._reset()
        if not self._parts and fragment != 0:
            self.dropped += 1  # the start of this message was lost
            return None
        self._seq = seq
        self._parts.append(data)
        self._next_fragment = fragment + 1
        if len(data) < MAX_FRAGMENT_BYTES or self._next_fragment == MAX_FRAGMENTS:
            whole = b"".join(self._parts)
            self._reset()
            self.messages += 1
            return whole
        return None

    def _reset(self) -> None:
        self._seq = None
        self._next_fragment = 0
        self._parts = []


def fragment(message: bytes, seq: int) -> list[tuple[int, bytes]]:
    """Split a message into (flags, data) fragments, as a ground station does (for tests)."""
    if len(message) > MAX_FRAGMENT_BYTES * MAX_FRAGMENTS:
        raise ValueError(f"{len(message)} bytes do not fit in {MAX_FRAGMENTS} fragments")
    if len(message) <= MAX_FRAGMENT_BYTES:
        return [(0, message)]
    parts = [message[i : i + MAX_FRAGMENT_BYTES] for i in range(0, len(message), 180)]
    if len(parts[-1]) == MAX_FRAGMENT_BYTES and len(parts) < MAX_FRAGMENTS:
        parts.append(b"")  # an exact multiple of 180: an empty fragment ends the message
    return [(0x01 | (n << 1) | ((seq & 0x1F) << 3), p) for n, p in enumerate(parts)]
