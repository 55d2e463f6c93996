"""Server→client responses: `hdr u8, action u8, target u16, error u8` then the payload (§5–§7).

GET replies with error 0 decode into one class per service; QUERY replies into `DescriptionReply`;
any reply with a non-zero error byte, and the (undocumented) acknowledgements of INSERT and
REPLACE, into `Ack`. A datagram whose first byte is 0x00 is an `ErrorTelegram`.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import ClassVar

from altar.pure.errors import PureDecodeError
from altar.pure.ids import DEFAULT_REQUEST_HEADER, Action, ErrorCode, ServiceId
from altar.pure.wire import (
    build,
    check_f32,
    check_f64,
    check_range,
    check_uint,
    expect_len,
    unpack,
)

_PREFIX = struct.Struct("<BBHB")
RESPONSE_PREFIX_SIZE = _PREFIX.size  # 5
_I32_MAX = (1 << 31) - 1


def _check_header(owner: str, header: int) -> None:
    check_range(owner, "header", header, 0x01, 0xFE)


def _prefix(header: int, action: int, target: int, error: int = ErrorCode.OK) -> bytes:
    return _PREFIX.pack(header, action, target, error)


@dataclass(frozen=True, slots=True)
class DirectoryEntry:
    """One directory row: a service's type code and its ID (= instance = target)."""

    type_code: int
    service: int

    def __post_init__(self) -> None:
        check_uint("DirectoryEntry", "type_code", self.type_code, "u16")
        check_uint("DirectoryEntry", "service", self.service, "u16")


@dataclass(frozen=True, slots=True)
class DirectoryReply:
    """GET Directory: n × {type u16, id u16}; entry 0 is the Directory itself (5+4n bytes)."""

    SERVICE: ClassVar[int] = ServiceId.DIRECTORY
    entries: tuple[DirectoryEntry, ...]
    header: int = DEFAULT_REQUEST_HEADER

    def __post_init__(self) -> None:
        _check_header("DirectoryReply", self.header)

    def encode(self) -> bytes:
        body = b"".join(struct.pack("<HH", e.type_code, e.service) for e in self.entries)
        return _prefix(self.header, Action.GET, self.SERVICE) + body

    @classmethod
    def decode_payload(cls, header: int, payload: bytes) -> DirectoryReply:
        if len(payload) % 4:
            raise PureDecodeError(f"DirectoryReply: payload of {len(payload)} bytes is not 4n")
        rows = struct.iter_unpack("<HH", payload)
        return build("DirectoryReply", lambda: cls(tuple(DirectoryEntry(*r) for r in rows), header))


@dataclass(frozen=True, slots=True)
class Subscription:
    """One active subscription: service ID and period in 10 ms cycles."""

    service: int
    period_cycles: int

    def __post_init__(self) -> None:
        check_uint("Subscription", "service", self.service, "u16")
        check_uint("Subscription", "period_cycles", self.period_cycles, "u8")


@dataclass(frozen=True, slots=True)
class NotificationReply:
    """GET Notification: n × {id u16, period u8} (5+3n bytes)."""

    SERVICE: ClassVar[int] = ServiceId.NOTIFICATION
    subscriptions: tuple[Subscription, ...]
    header: int = DEFAULT_REQUEST_HEADER

    def __post_init__(self) -> None:
        _check_header("NotificationReply", self.header)

    def encode(self) -> bytes:
        body = b"".join(struct.pack("<HB", s.service, s.period_cycles) for s in self.subscriptions)
        return _prefix(self.header, Action.GET, self.SERVICE) + body

    @classmethod
    def decode_payload(cls, header: int, payload: bytes) -> NotificationReply:
        if len(payload) % 3:
            raise PureDecodeError(f"NotificationReply: payload of {len(payload)} bytes is not 3n")
        rows = struct.iter_unpack("<HB", payload)
        return build(
            "NotificationReply", lambda: cls(tuple(Subscription(*r) for r in rows), header)
        )


@dataclass(frozen=True, slots=True)
class IoCardPropertiesReply:
    """GET IOCard: `Nb_AI, Nb_AO, Nb_DI, Nb_DO` as i32 (21 bytes). Counts must be ≥ 0."""

    SERVICE: ClassVar[int] = ServiceId.IOCARD
    n_ai: int
    n_ao: int
    n_di: int
    n_do: int
    header: int = DEFAULT_REQUEST_HEADER

    def __post_init__(self) -> None:
        _check_header("IoCardPropertiesReply", self.header)
        for name in ("n_ai", "n_ao", "n_di", "n_do"):
            check_range("IoCardPropertiesReply", name, getattr(self, name), 0, _I32_MAX)

    def encode(self) -> bytes:
        body = struct.pack("<iiii", self.n_ai, self.n_ao, self.n_di, self.n_do)
        return _prefix(self.header, Action.GET, self.SERVICE) + body

    @classmethod
    def decode_payload(cls, header: int, payload: bytes) -> IoCardPropertiesReply:
        expect_len("IoCardPropertiesReply payload", payload, 16)
        ai, ao, di, do = unpack("IoCardPropertiesReply", "<iiii", payload)
        return build("IoCardPropertiesReply", lambda: cls(ai, ao, di, do, header))


_GEOMETRY = struct.Struct("<7f")
_GEOMETRY_FIELDS = (
    "x_m",
    "y_m",
    "heading_rad",
    "fov_rad",
    "min_range_m",
    "max_range_m",
    "range_m",
)


@dataclass(frozen=True, slots=True)
class TelemeterGeometry:
    """One range sensor, robot frame (x forward, y left): pose, field of view, range limits, now."""

    x_m: float
    y_m: float
    heading_rad: float
    fov_rad: float
    min_range_m: float
    max_range_m: float
    range_m: float

    def __post_init__(self) -> None:
        for name in _GEOMETRY_FIELDS:
            check_f32("TelemeterGeometry", name, getattr(self, name))

    def pack(self) -> bytes:
        return _GEOMETRY.pack(*(getattr(self, n) for n in _GEOMETRY_FIELDS))


@dataclass(frozen=True, slots=True)
class TelemeterPropertiesReply:
    """GET Telemeter: `n i32`, then n × 7 f32 (9+28n bytes). Index 0 front, 1 rear."""

    SERVICE: ClassVar[int] = ServiceId.TELEMETER
    sensors: tuple[TelemeterGeometry, ...]
    header: int = DEFAULT_REQUEST_HEADER

    def __post_init__(self) -> None:
        _check_header("TelemeterPropertiesReply", self.header)

    def encode(self) -> bytes:
        body = struct.pack("<i", len(self.sensors)) + b"".join(s.pack() for s in self.sensors)
        return _prefix(self.header, Action.GET, self.SERVICE) + body

    @classmethod
    def decode_payload(cls, header: int, payload: bytes) -> TelemeterPropertiesReply:
        (n,) = unpack("TelemeterPropertiesReply", "<i", payload)
        if n < 0 or len(payload) != 4 + 28 * n:
            raise PureDecodeError(
                f"TelemeterPropertiesReply: n={n} does not fit a {len(payload)}-byte payload"
            )
        rows = _GEOMETRY.iter_unpack(payload[4:])
        return build(
            "TelemeterPropertiesReply",
            lambda: cls(tuple(TelemeterGeometry(*r) for r in rows), header),
        )


@dataclass(frozen=True, slots=True)
class BatteryPropertiesReply:
    """GET Battery: `NV f32` nominal V, `P f32` capacity A·h, `C u8` minimum operating % (14)."""

    SERVICE: ClassVar[int] = ServiceId.BATTERY
    nominal_voltage_v: float
    capacity_ah: float
    min_operating_pct: int
    header: int = DEFAULT_REQUEST_HEADER

    def __post_init__(self) -> None:
        _check_header("BatteryPropertiesReply", self.header)
        check_f32("BatteryPropertiesReply", "nominal_voltage_v", self.nominal_voltage_v)
        check_f32("BatteryPropertiesReply", "capacity_ah", self.capacity_ah)
        check_uint("BatteryPropertiesReply", "min_operating_pct", self.min_operating_pct, "u8")

    def encode(self) -> bytes:
        body = struct.pack("<ffB", self.nominal_voltage_v, self.capacity_ah, self.min_operating_pct)
        return _prefix(self.header, Action.GET, self.SERVICE) + body

    @classmethod
    def decode_payload(cls, header: int, payload: bytes) -> BatteryPropertiesReply:
        expect_len("BatteryPropertiesReply payload", payload, 9)
        nv, p, c = unpack("BatteryPropertiesReply", "<ffB", payload)
        return build("BatteryPropertiesReply", lambda: cls(nv, p, c, header))


@dataclass(frozen=True, slots=True)
class LocalizationPropertiesReply:
    """GET Localization: initial pose `X, Y, T` f64 (m, m, rad) and `State u32` flags (33)."""

    SERVICE: ClassVar[int] = ServiceId.LOCALIZATION
    x_m: float
    y_m: float
    heading_rad: float
    flags: int
    header: int = DEFAULT_REQUEST_HEADER

    def __post_init__(self) -> None:
        _check_header("LocalizationPropertiesReply", self.header)
        for name in ("x_m", "y_m", "heading_rad"):
            check_f64("LocalizationPropertiesReply", name, getattr(self, name))
        check_uint("LocalizationPropertiesReply", "flags", self.flags, "u32")

    def encode(self) -> bytes:
        body = struct.pack("<dddI", self.x_m, self.y_m, self.heading_rad, self.flags)
        return _prefix(self.header, Action.GET, self.SERVICE) + body

    @classmethod
    def decode_payload(cls, header: int, payload: bytes) -> LocalizationPropertiesReply:
        expect_len("LocalizationPropertiesReply payload", payload, 28)
        x, y, t, flags = unpack("LocalizationPropertiesReply", "<dddI", payload)
        return build("LocalizationPropertiesReply", lambda: cls(x, y, t, flags, header))


_DIFF_FIELDS = (
    "target_linear_mps",
    "target_angular_radps",
    "current_linear_mps",
    "current_angular_radps",
    "max_linear_mps",
    "min_linear_mps",
    "max_angular_radps",
    "min_angular_radps",
    "max_linear_accel_mps2",
    "min_linear_accel_mps2",
    "max_angular_accel_radps2",
    "min_angular_accel_radps2",
    "width_m",
)


@dataclass(frozen=True, slots=True)
class DifferentialPropertiesReply:
    """GET Differential: 13 f32 in the order TLS, TAS, CLS, CAS, MaxLS, MinLS, MaxAS, MinAS,
    MaxLA, MinLA, MaxAA, MinAA, Width (57 bytes). All in the base's own units.

    Note the order TLS, TAS, CLS, CAS here; the status telegram interleaves them differently.
    """

    SERVICE: ClassVar[int] = ServiceId.DIFFERENTIAL
    target_linear_mps: float
    target_angular_radps: float
    current_linear_mps: float
    current_angular_radps: float
    max_linear_mps: float
    min_linear_mps: float
    max_angular_radps: float
    min_angular_radps: float
    max_linear_accel_mps2: float
    min_linear_accel_mps2: float
    max_angular_accel_radps2: float
    min_angular_accel_radps2: float
    width_m: float
    header: int = DEFAULT_REQUEST_HEADER

    def __post_init__(self) -> None:
        _check_header("DifferentialPropertiesReply", self.header)
        for name in _DIFF_FIELDS:
            check_f32("DifferentialPropertiesReply", name, getattr(self, name))

    def encode(self) -> bytes:
        body = struct.pack("<13f", *(getattr(self, n) for n in _DIFF_FIELDS))
        return _prefix(self.header, Action.GET, self.SERVICE) + body

    @classmethod
    def decode_payload(cls, header: int, payload: bytes) -> DifferentialPropertiesReply:
        expect_len("DifferentialPropertiesReply payload", payload, 52)
        values = unpack("DifferentialPropertiesReply", "<13f", payload)
        fields = dict(zip(_DIFF_FIELDS, values, strict=True))
        return build("DifferentialPropertiesReply", lambda: cls(**fields, header=header))


@dataclass(frozen=True, slots=True)
class DescriptionReply:
    """QUERY reply: the prefix with action 01, then a `char` string filling the rest.

    Text is kept exactly (Latin-1, one character per byte, no terminator stripped).
    """

    target: int
    text: str
    header: int = DEFAULT_REQUEST_HEADER

    def __post_init__(self) -> None:
        _check_header("DescriptionReply", self.header)
        check_uint("DescriptionReply", "target", self.target, "u16")
        try:
            self.text.encode("latin-1")
        except UnicodeEncodeError as e:
            raise ValueError(f"DescriptionReply.text must be Latin-1, got {self.text!r}") from e

    def encode(self) -> bytes:
        return _prefix(self.header, Action.QUERY, self.target) + self.text.encode("latin-1")


@dataclass(frozen=True, slots=True)
class Ack:
    """Any other response: a refusal (error ≠ 0) or the acknowledgement of INSERT/REPLACE.

    `detail` keeps whatever follows the 5-byte prefix (normally nothing).
    """

    action: int
    target: int
    error: int = ErrorCode.OK
    detail: bytes = b""
    header: int = DEFAULT_REQUEST_HEADER

    def __post_init__(self) -> None:
        _check_header("Ack", self.header)
        check_uint("Ack", "action", self.action, "u8")
        check_uint("Ack", "target", self.target, "u16")
        check_uint("Ack", "error", self.error, "u8")
        if self.error == ErrorCode.OK and self.action in (Action.GET, Action.QUERY):
            raise ValueError(f"Ack: a successful action {self.action} reply carries a payload")

    @property
    def ok(self) -> bool:
        return self.error == ErrorCode.OK

    def encode(self) -> bytes:
        return _prefix(self.header, self.action, self.target, self.error) + self.detail


@dataclass(frozen=True, slots=True)
class ErrorTelegram:
    """A datagram whose first byte is 0x00. [M] gives no layout: `body` is what follows."""

    body: bytes = b""

    def encode(self) -> bytes:
        return b"\x00" + self.body


PropertiesReply = (
    DirectoryReply
    | NotificationReply
    | IoCardPropertiesReply
    | TelemeterPropertiesReply
    | BatteryPropertiesReply
    | LocalizationPropertiesReply
    | DifferentialPropertiesReply
)
Reply = PropertiesReply | DescriptionReply | Ack

_PROPERTIES: dict[
    int,
    type[DirectoryReply]
    | type[NotificationReply]
    | type[IoCardPropertiesReply]
    | type[TelemeterPropertiesReply]
    | type[BatteryPropertiesReply]
    | type[LocalizationPropertiesReply]
    | type[DifferentialPropertiesReply],
] = {
    c.SERVICE: c
    for c in (
        DirectoryReply,
        NotificationReply,
        IoCardPropertiesReply,
        TelemeterPropertiesReply,
        BatteryPropertiesReply,
        LocalizationPropertiesReply,
        DifferentialPropertiesReply,
    )
}


def decode_reply(data: bytes) -> Reply:
    """Decode one response datagram (first byte 0x01–0xFE)."""
    if len(data) < RESPONSE_PREFIX_SIZE:
        raise PureDecodeError(f"response: {len(data)} bytes, shorter than the 5-byte prefix")
    header, action, target, error = _PREFIX.unpack_from(data)
    if not 0x01 <= header <= 0xFE:
        raise PureDecodeError(f"response: header byte {header:#04x} is not 0x01..0xFE")
    payload = data[RESPONSE_PREFIX_SIZE:]
    if error != ErrorCode.OK or action not in (Action.GET, Action.QUERY):
        return build("Ack", lambda: Ack(action, target, error, payload, header))
    if action == Action.QUERY:
        text = payload.decode("latin-1")
        return build("DescriptionReply", lambda: DescriptionReply(target, text, header))
    cls = _PROPERTIES.get(target)
    if cls is None:
        raise PureDecodeError(f"response: no properties layout for service {target}")
    return cls.decode_payload(header, payload)
