"""RTCM 3 transport frames, sans-IO: preamble 0xD3, 6 reserved bits, a 10-bit length, the
payload, then a CRC-24Q over all of it. Only frames whose CRC holds are returned; anything else
is skipped byte by byte until the next frame (and counted)."""

from __future__ import annotations

from dataclasses import dataclass

PREAMBLE = 0xD3
HEADER_BYTES = 3
CRC_BYTES = 3
MAX_PAYLOAD_BYTES = 1023
#: Station position (ARP): with an MSM message, what lets a rover fix.
STATION_MESSAGES = frozenset({1005, 1006})
_POLY = 0x1864CFB


def _table() -> tuple[int, ...]:
    out = []
    for byte in range(256):
        crc = byte << 16
        for _ in range(8):
            crc <<= 1
            if crc & 0x1000000:
                crc ^= _POLY
        out.append(crc & 0xFFFFFF)
    return tuple(out)


_CRC_TABLE = _table()


def crc24q(data: bytes) -> int:
    """CRC-24Q (RTCM 10403, Qualcomm); 0 over a whole frame that includes its CRC."""
    crc = 0
    for b in data:
        crc = ((crc << 8) & 0xFFFFFF) ^ _CRC_TABLE[((crc >> 16) ^ b) & 0xFF]
    return crc


def frame(payload: bytes) -> bytes:
    """A transport frame around a payload (for tests and emulators)."""
    if len(payload) > MAX_PAYLOAD_BYTES:
        raise ValueError(f"RTCM payload of {len(payload)} bytes exceeds {MAX_PAYLOAD_BYTES}")
    head = bytes((PREAMBLE, len(payload) >> 8, len(payload) & 0xFF)) + payload
    return head + crc24q(head).to_bytes(3, "big")


def message_type(payload: bytes) -> int:
    """The 12-bit message number at the start of a payload (0 if too short)."""
    if len(payload) < 2:
        return 0
    return (payload[0] << 4) | (payload[1] >> 4)


def is_msm(number: int) -> bool:
    """Multiple Signal Messages MSM1–7 of GPS, GLONASS, Galileo, SBAS, QZSS, BeiDou, NavIC."""
    return 1071 <= number <= 1137 and 1 <= number % 10 <= 7


@dataclass(frozen=True, slots=True)
class RtcmFrame:
    raw: bytes

    @property
    def payload(self) -> bytes:
        return self.raw[HEADER_BYTES:-CRC_BYTES]

    @property
    def message_type(self) -> int:
        return message_type(self.payload)

    @property
    def gives_fix(self) -> bool:
        """A station position or an MSM observation message: what keeps a rover fixed."""
        t = self.message_type
        return t in STATION_MESSAGES or is_msm(t)


class RtcmFramer:
    """Feed bytes, get whole CRC-valid frames; garbage and bad frames are skipped and counted."""

    def __init__(self) -> None:
        self._buf = bytearray()
        self.frames = 0
        self.crc_failures = 0
        self.skipped_bytes = 0

    def feed(self, data: bytes) -> list[RtcmFrame]:
        self._buf += data
        out: list[RtcmFrame] = []
        buf = self._buf
        while True:
            start = buf.find(PREAMBLE)
            if start < 0:
                self.skipped_bytes += len(buf)
                buf.clear()
                break
            if start:
                self.skipped_bytes += start
                del buf[:start]
            if len(buf) < HEADER_BYTES:
                break
            if buf[1] & 0xFC:  # the reserved bits are zero in every real frame
                self.skipped_bytes += 1
                del buf[:1]
                continue
            total = HEADER_BYTES + ((buf[1] & 0x03) << 8 | buf[2]) + CRC_BYTES
            if len(buf) < total:
                break
            candidate = bytes(buf[:total])
            if crc24q(candidate) != 0:
                self.crc_failures += 1
                self.skipped_bytes += 1
                del buf[:1]  # resynchronise on the next preamble
                continue
            del buf[:total]
            self.frames += 1
            out.append(RtcmFrame(candidate))
        return out


def _bits(fields: list[tuple[int, int]]) -> bytes:
    """Big-endian bit packing of (value, width) fields (two's complement for negatives)."""
    acc = 0
    n = 0
    for value, width in fields:
        acc = (acc << width) | (value & ((1 << width) - 1))
        n += width
    pad = -n % 8
    return (acc << pad).to_bytes((n + pad) // 8, "big")


def encode_1005(station_id: int, ecef_m: tuple[float, float, float]) -> bytes:
    """A 1005 payload (station ARP, ECEF in 0.1 mm): what a simulated base station sends."""
    x, y, z = (round(c * 10_000) for c in ecef_m)
    return _bits(
        [
            (1005, 12), (station_id, 12), (0, 6), (1, 1), (0, 1), (1, 1), (0, 1),
            (x, 38), (0, 1), (0, 1), (y, 38), (0, 2), (z, 38),
        ]
    )  # fmt: skip
