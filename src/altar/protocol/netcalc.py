"""Section 7.2's network calculation, on the codec's real packet sizes (pure arithmetic).

The worksheets count a 60-byte TCP + IPv6 header per packet (20 + 40), merge up- and downstream and
assume no retransmission. Sizes here come from the codec, never typed in.
"""

from __future__ import annotations

from collections.abc import Sequence

from altar.protocol.codec import request_size, response_size, status_size
from altar.protocol.codes import CommandType, SensorId

TCP_IPV6_HEADER_BYTES = 60
#: TLS 1.3 record around each write: 5-byte header + 1 content-type byte + 16-byte AEAD tag.
TLS13_RECORD_OVERHEAD_BYTES = 22

#: Table 7.15, typical rates (kbit/s).
TYPICAL_KBITPS: dict[str, float] = {
    "GPRS": 56.0,
    "Internet via satellite phone": 9.6,
    "WiFi IEEE 802.11a": 25_000.0,
}

#: Section 7.2.1's three cases and table 7.16's update rates.
STATUS_CASES: dict[str, tuple[SensorId, ...]] = {
    "low": (SensorId.GPS,),
    "medium": (SensorId.GPS, SensorId.MAGNETOMETER),
    "high": (SensorId.GPS, SensorId.MAGNETOMETER, SensorId.DIFFERENTIAL),
}
RATES_HZ: tuple[float, ...] = (1.0, 10.0, 20.0)

#: The worksheets' own figures, for printing beside ours.
WORKSHEET_7_16_KBITPS: dict[str, tuple[float, float, float]] = {
    "low": (0.624, 6.24, 12.48),
    "medium": (1.184, 11.84, 23.68),
    "high": (1.744, 17.44, 34.88),
}
WORKSHEET_7_17_TEXT: dict[str, str] = {
    "GPRS": "2.52 ms",
    "Internet via satellite phone": "14.69 ms",
    "WiFi IEEE 802.11a": "5.64 μs",
}
WORKSHEET_7_17_BYTES = 141
WORKSHEET_7_2_3_BYTES = 133
WORKSHEET_7_2_3_KBITPS = 10.64
DRIVE_RATE_HZ = 10.0


def case_status_bytes(case: str) -> list[int]:
    """Bytes of each status packet of a 7.2.1 case."""
    return [status_size(s) for s in STATUS_CASES[case]]


def status_rate_kbitps(
    sizes: Sequence[int], rate_hz: float, *, coalesced: bool = False, record_bytes: int = 0
) -> float:
    """Data rate of periodic statuses (kbit/s): one TCP/IP header per packet, or per tick.

    `record_bytes`: extra bytes per segment (TLS13_RECORD_OVERHEAD_BYTES over TLS).
    """
    headers = 1 if coalesced and sizes else len(sizes)
    per_segment = TCP_IPV6_HEADER_BYTES + record_bytes
    return 8.0 * (headers * per_segment + sum(sizes)) * rate_hz / 1000.0


def exchange_bytes(command: CommandType) -> int:
    """Request + response of one command, each with its own TCP/IP header."""
    return request_size(command) + response_size(command) + 2 * TCP_IPV6_HEADER_BYTES


def transfer_time_s(n_bytes: float, kbitps: float) -> float:
    """Time to send n bytes at a rate in kbit/s (8 bits a byte)."""
    return 8.0 * n_bytes / (kbitps * 1000.0)


def worksheet_transfer_time_s(n_bytes: float, kbitps: float) -> float:
    """Table 7.17's arithmetic: bytes divided by kbit/s, read as ms (a factor 8 short)."""
    return n_bytes / (kbitps * 1000.0)


def drive_rate_kbitps(rate_hz: float = DRIVE_RATE_HZ) -> float:
    """7.2.3: Set differential request + response at rate_hz, each with its header."""
    return 8.0 * exchange_bytes(CommandType.SET_DIFFERENTIAL) * rate_hz / 1000.0
