"""Sans-IO wire codec: `encode(packet) -> bytes`, and one push decoder per direction.

A decoder takes bytes in any chunking (`feed`) and hands out whole packets (`next_packet`, or
iterate it). Undecodable bytes raise `ProtocolError` naming the byte and its offset in the whole
stream; after that the decoder stays failed and raises the same error again, because a stream
without lengths or checksums cannot be resynchronised. Packets before the bad byte come out first.
A field is judged only once all its bytes are in, so the chunking never changes the outcome.
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Iterator
from typing import Any

from altar.protocol.codes import (
    MAX_COMMAND_HEADER,
    MAX_WAYPOINTS_IN_RESPONSE,
    MIN_COMMAND_HEADER,
    STATUS_HEADER,
    SYSTEM_ERROR_HEADER,
    CommandType,
    SensorId,
)
from altar.protocol.errors import ProtocolError
from altar.protocol.packets import (
    Abort,
    AbortResponse,
    AddWaypoint,
    AddWaypointResponse,
    AimStatus,
    BatteryStatus,
    Cancel,
    CancelResponse,
    ClearWaypoints,
    ClearWaypointsResponse,
    DiagnosticsStatus,
    DifferentialStatus,
    GetMode,
    GetModeResponse,
    GetWaypoints,
    GetWaypointsResponse,
    GpsStatus,
    GuidanceStatus,
    LocalisationStatus,
    MagnetometerStatus,
    Packet,
    PoseStatus,
    Request,
    RobotPacket,
    SetDifferential,
    SetDifferentialResponse,
    SetMode,
    SetModeResponse,
    Status,
    Subscribe,
    SubscribeResponse,
    SystemErrorPacket,
)

# One layout per fixed-size packet: the struct of the whole packet, how many leading bytes are
# header/type (or header/sensorId) and not fields, and the class built from the remaining fields.
_S_HT = struct.Struct("<BB")
_S_HTB = struct.Struct("<BBB")
_S_HTBB = struct.Struct("<BBBB")
_S_SUB = struct.Struct("<BBBH")
_S_DIFF = struct.Struct("<BBff")
_S_LL = struct.Struct("<BBdd")
_S_MAG = struct.Struct("<BBd")
_S_LOC = struct.Struct("<BBdddI")
_S_GUID = struct.Struct("<BBBBHff")
_S_POSE = struct.Struct("<BBdddfBB")
_S_DIAG = struct.Struct("<BBfffffffBB")
_S_WP_HEAD = struct.Struct("<BBBBQ")
_S_POINT = struct.Struct("<dd")

#: Fixed size of the Get waypoints response without its points.
WAYPOINTS_RESPONSE_BASE_BYTES = _S_WP_HEAD.size + 1


def _req(
    s: struct.Struct, cls: Callable[..., Any]
) -> tuple[int, struct.Struct, Callable[..., Any]]:
    return s.size, s, cls


_REQUEST_LAYOUTS: dict[int, tuple[int, struct.Struct, Callable[..., Any]]] = {
    CommandType.SUBSCRIBE: _req(_S_SUB, Subscribe),
    CommandType.CANCEL: _req(_S_HTB, Cancel),
    CommandType.SET_MODE: _req(_S_HTB, SetMode),
    CommandType.GET_MODE: _req(_S_HT, GetMode),
    CommandType.ABORT: _req(_S_HT, Abort),
    CommandType.SET_DIFFERENTIAL: _req(_S_DIFF, SetDifferential),
    CommandType.ADD_WAYPOINT: _req(_S_LL, AddWaypoint),
    CommandType.CLEAR_WAYPOINTS: _req(_S_HT, ClearWaypoints),
    CommandType.GET_WAYPOINTS: _req(_S_HTBB, GetWaypoints),
}

# Responses: (size, struct, class); Get waypoints is variable and handled apart.
_RESPONSE_LAYOUTS: dict[int, tuple[int, struct.Struct, Callable[..., Any]]] = {
    CommandType.SUBSCRIBE: _req(_S_HTB, SubscribeResponse),
    CommandType.CANCEL: _req(_S_HTB, CancelResponse),
    CommandType.SET_MODE: _req(_S_HTB, SetModeResponse),
    CommandType.GET_MODE: _req(_S_HTBB, GetModeResponse),
    CommandType.ABORT: _req(_S_HTB, AbortResponse),
    CommandType.SET_DIFFERENTIAL: _req(_S_HTB, SetDifferentialResponse),
    CommandType.ADD_WAYPOINT: _req(_S_HTB, AddWaypointResponse),
    CommandType.CLEAR_WAYPOINTS: _req(_S_HTB, ClearWaypointsResponse),
}

_STATUS_LAYOUTS: dict[int, tuple[int, struct.Struct, Callable[..., Any]]] = {
    SensorId.GPS: _req(_S_LL, GpsStatus),
    SensorId.MAGNETOMETER: _req(_S_MAG, MagnetometerStatus),
    SensorId.BATTERY: _req(_S_HTBB, BatteryStatus),
    SensorId.LOCALISATION: _req(_S_LOC, LocalisationStatus),
    SensorId.DIFFERENTIAL: _req(_S_DIFF, DifferentialStatus),
    SensorId.GUIDANCE: _req(_S_GUID, GuidanceStatus),
    SensorId.POSE: _req(_S_POSE, PoseStatus),
    SensorId.AIM: _req(_S_LL, AimStatus),
    SensorId.DIAGNOSTICS: _req(_S_DIAG, DiagnosticsStatus),
}

# --------------------------------------------------------------------------- encoding


def _enc_requests() -> dict[type, Callable[[Any], bytes]]:
    t = CommandType
    return {
        Subscribe: lambda p: _S_SUB.pack(p.header, t.SUBSCRIBE, p.sensor_id, p.period_ticks),
        Cancel: lambda p: _S_HTB.pack(p.header, t.CANCEL, p.sensor_id),
        SetMode: lambda p: _S_HTB.pack(p.header, t.SET_MODE, p.mode),
        GetMode: lambda p: _S_HT.pack(p.header, t.GET_MODE),
        Abort: lambda p: _S_HT.pack(p.header, t.ABORT),
        SetDifferential: lambda p: _S_DIFF.pack(
            p.header, t.SET_DIFFERENTIAL, p.linear_mps, p.angular_radps
        ),
        AddWaypoint: lambda p: _S_LL.pack(p.header, t.ADD_WAYPOINT, p.lat_deg, p.lon_deg),
        ClearWaypoints: lambda p: _S_HT.pack(p.header, t.CLEAR_WAYPOINTS),
        GetWaypoints: lambda p: _S_HTBB.pack(p.header, t.GET_WAYPOINTS, p.from_index, p.to_index),
    }


def _enc_waypoints_response(p: GetWaypointsResponse) -> bytes:
    parts = [
        _S_WP_HEAD.pack(
            p.header, CommandType.GET_WAYPOINTS, p.from_index, p.to_index, len(p.waypoints)
        )
    ]
    parts.extend(_S_POINT.pack(lat, lon) for lat, lon in p.waypoints)
    parts.append(bytes((p.error,)))
    return b"".join(parts)


def _enc_robot() -> dict[type, Callable[[Any], bytes]]:
    s, ids = STATUS_HEADER, SensorId
    out: dict[type, Callable[[Any], bytes]] = {
        cls: (lambda ty: lambda p: _S_HTB.pack(p.header, ty, p.error))(cls.TYPE)
        for cls in (
            SubscribeResponse,
            CancelResponse,
            SetModeResponse,
            AbortResponse,
            SetDifferentialResponse,
            AddWaypointResponse,
            ClearWaypointsResponse,
        )
    }
    out[GetModeResponse] = lambda p: _S_HTBB.pack(p.header, CommandType.GET_MODE, p.mode, p.error)
    out[GetWaypointsResponse] = _enc_waypoints_response
    out[GpsStatus] = lambda p: _S_LL.pack(s, ids.GPS, p.lat_deg, p.lon_deg)
    out[MagnetometerStatus] = lambda p: _S_MAG.pack(s, ids.MAGNETOMETER, p.heading_deg)
    out[BatteryStatus] = lambda p: _S_HTBB.pack(s, ids.BATTERY, p.state, p.remaining_percent)
    out[LocalisationStatus] = lambda p: _S_LOC.pack(
        s, ids.LOCALISATION, p.theta_deg, p.lat_deg, p.lon_deg, p.state
    )
    out[DifferentialStatus] = lambda p: _S_DIFF.pack(
        s, ids.DIFFERENTIAL, p.linear_mps, p.angular_radps
    )
    out[GuidanceStatus] = lambda p: _S_GUID.pack(
        s, ids.GUIDANCE, p.mode, p.flags, p.segment_index, p.cross_track_m, p.distance_to_target_m
    )
    out[PoseStatus] = lambda p: _S_POSE.pack(
        s,
        ids.POSE,
        p.lat_deg,
        p.lon_deg,
        p.heading_deg,
        p.speed_mps,
        p.position_mode,
        p.satellites,
    )
    out[AimStatus] = lambda p: _S_LL.pack(s, ids.AIM, p.lat_deg, p.lon_deg)
    out[DiagnosticsStatus] = lambda p: _S_DIAG.pack(
        s,
        ids.DIAGNOSTICS,
        p.gps_latency_s,
        p.clock_offset_s,
        p.correction_age_s,
        p.antenna_x_m,
        p.antenna_y_m,
        p.yaw_rate_scale,
        p.speed_scale,
        p.flags,
        p.suspect,
    )
    out[SystemErrorPacket] = lambda p: _S_HT.pack(SYSTEM_ERROR_HEADER, p.code)
    return out


_ENCODERS: dict[type, Callable[[Any], bytes]] = {**_enc_requests(), **_enc_robot()}


def encode(packet: Packet) -> bytes:
    """The packet's bytes on the wire."""
    try:
        enc = _ENCODERS[type(packet)]
    except KeyError:
        raise TypeError(f"not a protocol packet: {packet!r}") from None
    return enc(packet)


def status_size(sensor_id: int) -> int:
    """Bytes of one status of this sensor on the wire (KeyError if the sensor has no status)."""
    return _STATUS_LAYOUTS[sensor_id][0]


def request_size(command: CommandType) -> int:
    return _REQUEST_LAYOUTS[command][0]


def response_size(command: CommandType, n_waypoints: int = 0) -> int:
    if command == CommandType.GET_WAYPOINTS:
        return WAYPOINTS_RESPONSE_BASE_BYTES + _S_POINT.size * n_waypoints
    return _RESPONSE_LAYOUTS[command][0]


# --------------------------------------------------------------------------- decoding


class _Decoder:
    """Buffer, stream offset and failure state shared by both directions."""

    __slots__ = ("_base", "_buf", "_error", "_pos")

    def __init__(self) -> None:
        self._buf = bytearray()
        self._pos = 0  # index in _buf of the next undecoded byte
        self._base = 0  # stream offset of _buf[0]
        self._error: ProtocolError | None = None

    def feed(self, data: bytes | bytearray | memoryview) -> None:
        """Append received bytes (any chunking)."""
        if self._pos > 65536 and self._pos * 2 > len(self._buf):
            del self._buf[: self._pos]
            self._base += self._pos
            self._pos = 0
        self._buf += data

    @property
    def offset(self) -> int:
        """Stream offset of the next undecoded byte."""
        return self._base + self._pos

    @property
    def pending(self) -> int:
        """Bytes received but not yet part of a whole packet."""
        return len(self._buf) - self._pos

    def _fail(self, index: int, reason: str) -> ProtocolError:
        self._error = ProtocolError(self._base + index, self._buf[index], reason)
        return self._error

    def end_of_stream(self) -> None:
        """The peer closed: raise if the stream stopped inside a packet."""
        if self._error is not None:
            raise self._error
        if self.pending:
            raise self._fail(self._pos, f"stream ended inside a packet ({self.pending} bytes)")

    def next_packet(self) -> Any:  # overridden with a precise type
        raise NotImplementedError


class RequestDecoder(_Decoder):
    """Robot side: decodes the MCC's requests."""

    __slots__ = ()

    def next_packet(self) -> Request | None:
        """The next whole request, None if more bytes are needed; raises ProtocolError."""
        if self._error is not None:
            raise self._error
        buf, pos = self._buf, self._pos
        avail = len(buf) - pos
        if avail < 1:
            return None
        header = buf[pos]
        if not MIN_COMMAND_HEADER <= header <= MAX_COMMAND_HEADER:
            raise self._fail(pos, "not a command header (0x01–0xFE)")
        if avail < 2:
            return None
        layout = _REQUEST_LAYOUTS.get(buf[pos + 1])
        if layout is None:
            raise self._fail(pos + 1, "unknown command type")
        size, st, cls = layout
        if avail < size:
            return None
        fields = st.unpack_from(buf, pos)
        self._pos = pos + size
        packet: Request = cls(fields[0], *fields[2:])
        return packet

    def __iter__(self) -> Iterator[Request]:
        while (p := self.next_packet()) is not None:
            yield p


class RobotPacketDecoder(_Decoder):
    """MCC side: decodes the robot's responses, statuses and system errors."""

    __slots__ = ()

    def next_packet(self) -> RobotPacket | None:
        """The next whole packet, None if more bytes are needed; raises ProtocolError."""
        if self._error is not None:
            raise self._error
        buf, pos = self._buf, self._pos
        avail = len(buf) - pos
        if avail < 2:
            return None
        header = buf[pos]
        if header == STATUS_HEADER:
            layout = _STATUS_LAYOUTS.get(buf[pos + 1])
            if layout is None:
                raise self._fail(pos + 1, "no status layout for this sensor id")
            size, st, cls = layout
            if avail < size:
                return None
            self._pos = pos + size
            status: Status = cls(*st.unpack_from(buf, pos)[2:])
            return status
        if header == SYSTEM_ERROR_HEADER:
            self._pos = pos + 2
            return SystemErrorPacket(buf[pos + 1])
        ctype = buf[pos + 1]
        if ctype == CommandType.GET_WAYPOINTS:
            return self._waypoints(pos, avail)
        layout = _RESPONSE_LAYOUTS.get(ctype)
        if layout is None:
            raise self._fail(pos + 1, "unknown command type")
        size, st, cls = layout
        if avail < size:
            return None
        fields = st.unpack_from(buf, pos)
        self._pos = pos + size
        response: RobotPacket = cls(fields[0], *fields[2:])
        return response

    def _waypoints(self, pos: int, avail: int) -> GetWaypointsResponse | None:
        if avail < _S_WP_HEAD.size:
            return None
        header, _, from_index, to_index, n = _S_WP_HEAD.unpack_from(self._buf, pos)
        if n > MAX_WAYPOINTS_IN_RESPONSE:
            # The offending byte: the first one of N that takes it past the limit.
            first = next(i for i in range(2, 8) if self._buf[pos + 4 + i])
            raise self._fail(pos + 4 + first, f"waypoint count N = {n} is above 65535")
        size = WAYPOINTS_RESPONSE_BASE_BYTES + _S_POINT.size * n
        if avail < size:
            return None
        start = pos + _S_WP_HEAD.size
        points = tuple(_S_POINT.iter_unpack(bytes(self._buf[start : start + 16 * n])))
        self._pos = pos + size
        return GetWaypointsResponse(header, from_index, to_index, points, self._buf[pos + size - 1])

    def __iter__(self) -> Iterator[RobotPacket]:
        while (p := self.next_packet()) is not None:
            yield p
