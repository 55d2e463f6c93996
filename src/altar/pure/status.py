"""Status notifications, server→client: `FF, service u16, timestamp u64` then the payload (§8).

Timestamps count 10 ms low-level cycles since power-on. Speeds are in the base's own units.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import ClassVar

from altar.pure.ids import STATUS_HEADER, TICK_S, BatteryState, LocalizationFlag, ServiceId
from altar.pure.layout import StatusLayout
from altar.pure.wire import (
    bit_bytes,
    build,
    check_f32,
    check_f32s,
    check_f64,
    check_range,
    check_uint,
    expect_len,
    pack_bits,
    unpack,
    unpack_bits,
)

_PREFIX = struct.Struct("<BHQ")
STATUS_PREFIX_SIZE = _PREFIX.size  # 11


def _prefix(service: int, ticks: int) -> bytes:
    return _PREFIX.pack(STATUS_HEADER, service, ticks)


def _check_ticks(owner: str, ticks: int) -> None:
    check_uint(owner, "timestamp_ticks", ticks, "u64")


@dataclass(frozen=True, slots=True)
class IoCardStatus:
    """IOCard: `AI[n] f32` (mostly volts), then DI packed 8 per byte (bit k of byte j = DI 8j+k)."""

    SERVICE: ClassVar[int] = ServiceId.IOCARD
    timestamp_ticks: int
    analog_inputs: tuple[float, ...]
    digital_inputs: tuple[bool, ...]

    def __post_init__(self) -> None:
        _check_ticks("IoCardStatus", self.timestamp_ticks)
        check_f32s("IoCardStatus", "analog_inputs", self.analog_inputs)

    def encode(self) -> bytes:
        ai = struct.pack(f"<{len(self.analog_inputs)}f", *self.analog_inputs)
        return _prefix(self.SERVICE, self.timestamp_ticks) + ai + pack_bits(self.digital_inputs)

    @classmethod
    def decode(cls, data: bytes, layout: StatusLayout) -> IoCardStatus:
        n, m = layout.n_ai, layout.n_di
        expect_len("IoCardStatus", data, STATUS_PREFIX_SIZE + 4 * n + bit_bytes(m))
        _, _, ticks = _PREFIX.unpack_from(data)
        ai = unpack("IoCardStatus", f"<{n}f", data, STATUS_PREFIX_SIZE)
        di = unpack_bits(data[STATUS_PREFIX_SIZE + 4 * n :], m)
        return build("IoCardStatus", lambda: cls(ticks, ai, di))


@dataclass(frozen=True, slots=True)
class TelemeterStatus:
    """Telemeter: one `f32` distance per sensor (m)."""

    SERVICE: ClassVar[int] = ServiceId.TELEMETER
    timestamp_ticks: int
    ranges_m: tuple[float, ...]

    def __post_init__(self) -> None:
        _check_ticks("TelemeterStatus", self.timestamp_ticks)
        check_f32s("TelemeterStatus", "ranges_m", self.ranges_m)

    def encode(self) -> bytes:
        body = struct.pack(f"<{len(self.ranges_m)}f", *self.ranges_m)
        return _prefix(self.SERVICE, self.timestamp_ticks) + body

    @classmethod
    def decode(cls, data: bytes, layout: StatusLayout) -> TelemeterStatus:
        n = layout.n_telemeters
        expect_len("TelemeterStatus", data, STATUS_PREFIX_SIZE + 4 * n)
        _, _, ticks = _PREFIX.unpack_from(data)
        ranges = unpack("TelemeterStatus", f"<{n}f", data, STATUS_PREFIX_SIZE)
        return build("TelemeterStatus", lambda: cls(ticks, ranges))


@dataclass(frozen=True, slots=True)
class BatteryStatus:
    """Battery: `State u8` (BatteryState), `Remaining u8` percent (13 bytes)."""

    SERVICE: ClassVar[int] = ServiceId.BATTERY
    timestamp_ticks: int
    state: int
    remaining_pct: int

    def __post_init__(self) -> None:
        _check_ticks("BatteryStatus", self.timestamp_ticks)
        check_range("BatteryStatus", "state", self.state, min(BatteryState), max(BatteryState))
        check_range("BatteryStatus", "remaining_pct", self.remaining_pct, 0, 100)

    def encode(self) -> bytes:
        return _prefix(self.SERVICE, self.timestamp_ticks) + bytes((self.state, self.remaining_pct))

    @classmethod
    def decode(cls, data: bytes, layout: StatusLayout | None = None) -> BatteryStatus:
        expect_len("BatteryStatus", data, 13)
        _, _, ticks, state, pct = unpack("BatteryStatus", "<BHQBB", data)
        return build("BatteryStatus", lambda: cls(ticks, state, pct))


@dataclass(frozen=True, slots=True)
class LocalizationStatus:
    """Localization: odometry pose `X, Y, T` f64 (base units: m, m, rad CCW), `State u32` (39)."""

    SERVICE: ClassVar[int] = ServiceId.LOCALIZATION
    timestamp_ticks: int
    x_m: float
    y_m: float
    heading_rad: float
    flags: int

    def __post_init__(self) -> None:
        _check_ticks("LocalizationStatus", self.timestamp_ticks)
        for name in ("x_m", "y_m", "heading_rad"):
            check_f64("LocalizationStatus", name, getattr(self, name))
        check_uint("LocalizationStatus", "flags", self.flags, "u32")

    @property
    def valid(self) -> bool:
        """The pose is usable: neither the Invalid nor the Error bit is set."""
        return not self.flags & (LocalizationFlag.INVALID | LocalizationFlag.ERROR)

    def encode(self) -> bytes:
        body = struct.pack("<dddI", self.x_m, self.y_m, self.heading_rad, self.flags)
        return _prefix(self.SERVICE, self.timestamp_ticks) + body

    @classmethod
    def decode(cls, data: bytes, layout: StatusLayout | None = None) -> LocalizationStatus:
        expect_len("LocalizationStatus", data, 39)
        _, _, ticks, x, y, t, flags = unpack("LocalizationStatus", "<BHQdddI", data)
        return build("LocalizationStatus", lambda: cls(ticks, x, y, t, flags))


@dataclass(frozen=True, slots=True)
class DifferentialStatus:
    """Differential: `TLS, CLS, TAS, CAS` f32 (27 bytes), target and current speeds interleaved.

    Base units: m/s and rad/s (true = × wheel factor on the ASETA robot).
    """

    SERVICE: ClassVar[int] = ServiceId.DIFFERENTIAL
    timestamp_ticks: int
    target_linear_mps: float
    current_linear_mps: float
    target_angular_radps: float
    current_angular_radps: float

    def __post_init__(self) -> None:
        _check_ticks("DifferentialStatus", self.timestamp_ticks)
        for name in (
            "target_linear_mps",
            "current_linear_mps",
            "target_angular_radps",
            "current_angular_radps",
        ):
            check_f32("DifferentialStatus", name, getattr(self, name))

    def encode(self) -> bytes:
        body = struct.pack(
            "<4f",
            self.target_linear_mps,
            self.current_linear_mps,
            self.target_angular_radps,
            self.current_angular_radps,
        )
        return _prefix(self.SERVICE, self.timestamp_ticks) + body

    @classmethod
    def decode(cls, data: bytes, layout: StatusLayout | None = None) -> DifferentialStatus:
        expect_len("DifferentialStatus", data, 27)
        _, _, ticks, tls, cls_, tas, cas = unpack("DifferentialStatus", "<BHQ4f", data)
        return build("DifferentialStatus", lambda: cls(ticks, tls, cls_, tas, cas))


Status = IoCardStatus | TelemeterStatus | BatteryStatus | LocalizationStatus | DifferentialStatus


def ticks_to_s(ticks: int) -> float:
    """A status timestamp in seconds since the base powered on."""
    return ticks * TICK_S
