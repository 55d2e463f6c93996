"""Commands, client→server: `FF, service u16` then the payload; no action, no timestamp (§9)."""

from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import ClassVar

from altar.pure.ids import STATUS_HEADER, ServiceId
from altar.pure.layout import StatusLayout
from altar.pure.wire import (
    bit_bytes,
    build,
    check_f32,
    check_f32s,
    expect_len,
    pack_bits,
    unpack,
    unpack_bits,
)

_PREFIX = struct.Struct("<BH")
COMMAND_PREFIX_SIZE = _PREFIX.size  # 3


@dataclass(frozen=True, slots=True)
class DifferentialCommand:
    """Set the velocity: `FF 06 00, TLS f32 m/s, TAS f32 rad/s` (11 bytes), base units.

    ω > 0 turns left (counter-clockwise seen from above, inferred from the X-forward/Y-left
    frame). The base stops if no command arrives within its watchdog delay (1000 ms default).
    """

    SERVICE: ClassVar[int] = ServiceId.DIFFERENTIAL
    linear_mps: float
    angular_radps: float

    def __post_init__(self) -> None:
        check_f32("DifferentialCommand", "linear_mps", self.linear_mps)
        check_f32("DifferentialCommand", "angular_radps", self.angular_radps)

    def encode(self) -> bytes:
        return _PREFIX.pack(STATUS_HEADER, self.SERVICE) + struct.pack(
            "<ff", self.linear_mps, self.angular_radps
        )

    @classmethod
    def decode(cls, data: bytes, layout: StatusLayout | None = None) -> DifferentialCommand:
        expect_len("DifferentialCommand", data, 11)
        _, _, v, w = unpack("DifferentialCommand", "<BHff", data)
        return build("DifferentialCommand", lambda: cls(v, w))


@dataclass(frozen=True, slots=True)
class IoCardCommand:
    """Set outputs: `FF 02 00, AO[nAO] f32, DO packed 8 per byte` (RobuROC4: 4 bytes).

    DO 0 is the low-level watchdog output; the base does not let the service drive it.
    """

    SERVICE: ClassVar[int] = ServiceId.IOCARD
    analog_outputs: tuple[float, ...]
    digital_outputs: tuple[bool, ...]

    def __post_init__(self) -> None:
        check_f32s("IoCardCommand", "analog_outputs", self.analog_outputs)

    def encode(self) -> bytes:
        ao = struct.pack(f"<{len(self.analog_outputs)}f", *self.analog_outputs)
        return _PREFIX.pack(STATUS_HEADER, self.SERVICE) + ao + pack_bits(self.digital_outputs)

    @classmethod
    def decode(cls, data: bytes, layout: StatusLayout) -> IoCardCommand:
        n, m = layout.n_ao, layout.n_do
        expect_len("IoCardCommand", data, COMMAND_PREFIX_SIZE + 4 * n + bit_bytes(m))
        ao = unpack("IoCardCommand", f"<{n}f", data, COMMAND_PREFIX_SIZE)
        do = unpack_bits(data[COMMAND_PREFIX_SIZE + 4 * n :], m)
        return build("IoCardCommand", lambda: cls(ao, do))


Command = DifferentialCommand | IoCardCommand
