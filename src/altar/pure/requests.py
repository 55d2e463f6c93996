"""Client→server requests: `hdr u8, action u8, target u16`, then the payload (§5–§7, §10)."""

from __future__ import annotations

import struct
from dataclasses import dataclass

from altar.pure.errors import PureDecodeError
from altar.pure.ids import DEFAULT_REQUEST_HEADER, Action, ServiceId
from altar.pure.wire import build, check_f64, check_range, check_uint, expect_len, unpack

_PREFIX = struct.Struct("<BBH")
REQUEST_PREFIX_SIZE = _PREFIX.size  # 4


def _check_header(owner: str, header: int) -> None:
    # 0x00 marks error telegrams and 0xFF statuses/commands; a request header is anything else.
    check_range(owner, "header", header, 0x01, 0xFE)


@dataclass(frozen=True, slots=True)
class GetProperties:
    """GET a service's properties: `hdr, 00, service u16` (4 bytes)."""

    service: int
    header: int = DEFAULT_REQUEST_HEADER

    def __post_init__(self) -> None:
        _check_header("GetProperties", self.header)
        check_uint("GetProperties", "service", self.service, "u16")

    def encode(self) -> bytes:
        return _PREFIX.pack(self.header, Action.GET, self.service)

    @classmethod
    def decode(cls, data: bytes) -> GetProperties:
        expect_len("GetProperties", data, 4)
        header, action, service = unpack("GetProperties", "<BBH", data)
        if action != Action.GET:
            raise PureDecodeError(f"GetProperties: action {action!r} is not GET (0)")
        return build("GetProperties", lambda: cls(service, header))


@dataclass(frozen=True, slots=True)
class QueryDirectory:
    """QUERY the description string of directory entry `list_id`: `hdr, 01, 00 00, id u16` (6)."""

    list_id: int
    header: int = DEFAULT_REQUEST_HEADER

    def __post_init__(self) -> None:
        _check_header("QueryDirectory", self.header)
        check_uint("QueryDirectory", "list_id", self.list_id, "u16")

    def encode(self) -> bytes:
        return _PREFIX.pack(self.header, Action.QUERY, ServiceId.DIRECTORY) + struct.pack(
            "<H", self.list_id
        )

    @classmethod
    def decode(cls, data: bytes) -> QueryDirectory:
        expect_len("QueryDirectory", data, 6)
        header, action, target, list_id = unpack("QueryDirectory", "<BBHH", data)
        if action != Action.QUERY or target != ServiceId.DIRECTORY:
            raise PureDecodeError(f"QueryDirectory: action/target {action}/{target} is not 1/0")
        return build("QueryDirectory", lambda: cls(list_id, header))


@dataclass(frozen=True, slots=True)
class QueryIoCard:
    """QUERY the name of one I/O: `hdr, 01, 02 00, type u8 (IoType), index i32` (9 bytes)."""

    io_type: int
    index: int
    header: int = DEFAULT_REQUEST_HEADER

    def __post_init__(self) -> None:
        _check_header("QueryIoCard", self.header)
        check_uint("QueryIoCard", "io_type", self.io_type, "u8")
        check_range("QueryIoCard", "index", self.index, -(1 << 31), (1 << 31) - 1)

    def encode(self) -> bytes:
        return _PREFIX.pack(self.header, Action.QUERY, ServiceId.IOCARD) + struct.pack(
            "<Bi", self.io_type, self.index
        )

    @classmethod
    def decode(cls, data: bytes) -> QueryIoCard:
        expect_len("QueryIoCard", data, 9)
        header, action, target, io_type, index = unpack("QueryIoCard", "<BBHBi", data)
        if action != Action.QUERY or target != ServiceId.IOCARD:
            raise PureDecodeError(f"QueryIoCard: action/target {action}/{target} is not 1/2")
        return build(
            "QueryIoCard",
            lambda: cls(io_type, index, header),
        )


@dataclass(frozen=True, slots=True)
class Subscribe:
    """INSERT on Notification: `hdr, 04, 01 00, service u16, period u8` (7 bytes).

    `period_cycles` counts 10 ms cycles (1–255 = 10–2550 ms). 0 is representable on the wire but
    its meaning is undocumented; this project's emulator treats it as "cancel".
    """

    service: int
    period_cycles: int
    header: int = DEFAULT_REQUEST_HEADER

    def __post_init__(self) -> None:
        _check_header("Subscribe", self.header)
        check_uint("Subscribe", "service", self.service, "u16")
        check_uint("Subscribe", "period_cycles", self.period_cycles, "u8")

    def encode(self) -> bytes:
        return _PREFIX.pack(self.header, Action.INSERT, ServiceId.NOTIFICATION) + struct.pack(
            "<HB", self.service, self.period_cycles
        )

    @classmethod
    def decode(cls, data: bytes) -> Subscribe:
        expect_len("Subscribe", data, 7)
        header, action, target, service, period = unpack("Subscribe", "<BBHHB", data)
        if action != Action.INSERT or target != ServiceId.NOTIFICATION:
            raise PureDecodeError(f"Subscribe: action/target {action}/{target} is not 4/1")
        return build(
            "Subscribe",
            lambda: cls(service, period, header),
        )


@dataclass(frozen=True, slots=True)
class ReplaceLocalization:
    """REPLACE the odometry pose: `hdr, 02, 05 00, ts u64, X f64, Y f64, T f64` (36 bytes).

    Pose in the base's main frame and units (m, rad CCW). The timestamp is "not used but
    mandatory" [M]; [D] sends 1337 because 0 may be refused.
    """

    x_m: float
    y_m: float
    heading_rad: float
    timestamp_ticks: int = 1337
    header: int = DEFAULT_REQUEST_HEADER

    def __post_init__(self) -> None:
        _check_header("ReplaceLocalization", self.header)
        check_uint("ReplaceLocalization", "timestamp_ticks", self.timestamp_ticks, "u64")
        for name in ("x_m", "y_m", "heading_rad"):
            check_f64("ReplaceLocalization", name, getattr(self, name))

    def encode(self) -> bytes:
        return _PREFIX.pack(self.header, Action.REPLACE, ServiceId.LOCALIZATION) + struct.pack(
            "<Qddd", self.timestamp_ticks, self.x_m, self.y_m, self.heading_rad
        )

    @classmethod
    def decode(cls, data: bytes) -> ReplaceLocalization:
        expect_len("ReplaceLocalization", data, 36)
        header, action, target, ts, x, y, t = unpack("ReplaceLocalization", "<BBHQddd", data)
        if action != Action.REPLACE or target != ServiceId.LOCALIZATION:
            raise PureDecodeError(f"ReplaceLocalization: action/target {action}/{target} not 2/5")
        return build(
            "ReplaceLocalization",
            lambda: cls(x, y, t, ts, header),
        )


@dataclass(frozen=True, slots=True)
class OtherRequest:
    """A request with a valid prefix but an action/target pair this codec has no layout for.

    A server answers it with an error response (unknown action, action not supported).
    """

    action: int
    target: int
    payload: bytes = b""
    header: int = DEFAULT_REQUEST_HEADER

    def __post_init__(self) -> None:
        _check_header("OtherRequest", self.header)
        check_uint("OtherRequest", "action", self.action, "u8")
        check_uint("OtherRequest", "target", self.target, "u16")

    def encode(self) -> bytes:
        return _PREFIX.pack(self.header, self.action, self.target) + self.payload


Request = (
    GetProperties | QueryDirectory | QueryIoCard | Subscribe | ReplaceLocalization | OtherRequest
)
