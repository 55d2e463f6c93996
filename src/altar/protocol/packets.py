"""Every packet of the contract as a frozen dataclass, validated on construction.

Fields hold what the wire can carry: integers in their wire range, floats as Python floats. An f32
field is rounded to binary32 on construction, so a packet equals its own decoded bytes. Semantic
checks (NaN, speed limits, known sensors…) belong to the robot, which answers them with an error
code; the codec carries any value the wire can hold.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from typing import ClassVar

from altar.protocol.codes import (
    MAX_COMMAND_HEADER,
    MAX_WAYPOINTS_IN_RESPONSE,
    MIN_COMMAND_HEADER,
    CommandType,
    SensorId,
)

_F32 = struct.Struct("<f")


def _int(owner: str, name: str, value: object, bits: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ValueError(f"{owner}.{name} must be an int, got {value!r}")
    if not 0 <= value < (1 << bits):
        raise ValueError(f"{owner}.{name} = {value!r} does not fit u{bits}")


def _header(owner: str, value: object) -> None:
    _int(owner, "header", value, 8)
    assert isinstance(value, int)
    if not MIN_COMMAND_HEADER <= value <= MAX_COMMAND_HEADER:
        raise ValueError(f"{owner}.header = 0x{value:02X} is not a command header (0x01–0xFE)")


def _f64(obj: object, owner: str, name: str) -> None:
    value = getattr(obj, name)
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"{owner}.{name} must be a float, got {value!r}")
    if type(value) is not float:
        object.__setattr__(obj, name, float(value))


def _f32(obj: object, owner: str, name: str) -> None:
    _f64(obj, owner, name)
    value: float = getattr(obj, name)
    if math.isnan(value) or math.isinf(value):
        return
    try:
        rounded: float = _F32.unpack(_F32.pack(value))[0]
    except OverflowError:
        raise ValueError(f"{owner}.{name} = {value!r} is beyond binary32 range") from None
    if rounded != value:
        object.__setattr__(obj, name, rounded)


# ----------------------------------------------------------------------- requests (MCC → robot)


@dataclass(frozen=True, slots=True)
class Subscribe:
    """Subscription request: send `sensor_id` every `period_ticks` × 10 ms."""

    TYPE: ClassVar[CommandType] = CommandType.SUBSCRIBE
    header: int
    sensor_id: int
    period_ticks: int

    def __post_init__(self) -> None:
        _header("Subscribe", self.header)
        _int("Subscribe", "sensor_id", self.sensor_id, 8)
        _int("Subscribe", "period_ticks", self.period_ticks, 16)


@dataclass(frozen=True, slots=True)
class Cancel:
    """Cancellation request for one sensor's statuses."""

    TYPE: ClassVar[CommandType] = CommandType.CANCEL
    header: int
    sensor_id: int

    def __post_init__(self) -> None:
        _header("Cancel", self.header)
        _int("Cancel", "sensor_id", self.sensor_id, 8)


@dataclass(frozen=True, slots=True)
class SetMode:
    """Set operation mode (1 auto, 2 manual, 3 calibrate; other values are answered 0x03)."""

    TYPE: ClassVar[CommandType] = CommandType.SET_MODE
    header: int
    mode: int

    def __post_init__(self) -> None:
        _header("SetMode", self.header)
        _int("SetMode", "mode", self.mode, 8)


@dataclass(frozen=True, slots=True)
class GetMode:
    TYPE: ClassVar[CommandType] = CommandType.GET_MODE
    header: int

    def __post_init__(self) -> None:
        _header("GetMode", self.header)


@dataclass(frozen=True, slots=True)
class Abort:
    TYPE: ClassVar[CommandType] = CommandType.ABORT
    header: int

    def __post_init__(self) -> None:
        _header("Abort", self.header)


@dataclass(frozen=True, slots=True)
class SetDifferential:
    """Manual drive command: true linear speed (m/s) and angular speed (rad/s, CCW positive)."""

    TYPE: ClassVar[CommandType] = CommandType.SET_DIFFERENTIAL
    header: int
    linear_mps: float
    angular_radps: float

    def __post_init__(self) -> None:
        _header("SetDifferential", self.header)
        _f32(self, "SetDifferential", "linear_mps")
        _f32(self, "SetDifferential", "angular_radps")


@dataclass(frozen=True, slots=True)
class AddWaypoint:
    """Append a waypoint (WGS-84 decimal degrees) to the route."""

    TYPE: ClassVar[CommandType] = CommandType.ADD_WAYPOINT
    header: int
    lat_deg: float
    lon_deg: float

    def __post_init__(self) -> None:
        _header("AddWaypoint", self.header)
        _f64(self, "AddWaypoint", "lat_deg")
        _f64(self, "AddWaypoint", "lon_deg")


@dataclass(frozen=True, slots=True)
class ClearWaypoints:
    TYPE: ClassVar[CommandType] = CommandType.CLEAR_WAYPOINTS
    header: int

    def __post_init__(self) -> None:
        _header("ClearWaypoints", self.header)


@dataclass(frozen=True, slots=True)
class GetWaypoints:
    """Get waypoints `from_index`..`to_index` (1-based, inclusive; 0 = first / last)."""

    TYPE: ClassVar[CommandType] = CommandType.GET_WAYPOINTS
    header: int
    from_index: int = 0
    to_index: int = 0

    def __post_init__(self) -> None:
        _header("GetWaypoints", self.header)
        _int("GetWaypoints", "from_index", self.from_index, 8)
        _int("GetWaypoints", "to_index", self.to_index, 8)


Request = (
    Subscribe
    | Cancel
    | SetMode
    | GetMode
    | Abort
    | SetDifferential
    | AddWaypoint
    | ClearWaypoints
    | GetWaypoints
)

# ----------------------------------------------------------------------- responses (robot → MCC)


def _response(owner: str, header: int, error: int) -> None:
    _header(owner, header)
    _int(owner, "error", error, 8)


@dataclass(frozen=True, slots=True)
class SubscribeResponse:
    TYPE: ClassVar[CommandType] = CommandType.SUBSCRIBE
    header: int
    error: int

    def __post_init__(self) -> None:
        _response("SubscribeResponse", self.header, self.error)


@dataclass(frozen=True, slots=True)
class CancelResponse:
    TYPE: ClassVar[CommandType] = CommandType.CANCEL
    header: int
    error: int

    def __post_init__(self) -> None:
        _response("CancelResponse", self.header, self.error)


@dataclass(frozen=True, slots=True)
class SetModeResponse:
    TYPE: ClassVar[CommandType] = CommandType.SET_MODE
    header: int
    error: int

    def __post_init__(self) -> None:
        _response("SetModeResponse", self.header, self.error)


@dataclass(frozen=True, slots=True)
class GetModeResponse:
    TYPE: ClassVar[CommandType] = CommandType.GET_MODE
    header: int
    mode: int
    error: int

    def __post_init__(self) -> None:
        _response("GetModeResponse", self.header, self.error)
        _int("GetModeResponse", "mode", self.mode, 8)


@dataclass(frozen=True, slots=True)
class AbortResponse:
    TYPE: ClassVar[CommandType] = CommandType.ABORT
    header: int
    error: int

    def __post_init__(self) -> None:
        _response("AbortResponse", self.header, self.error)


@dataclass(frozen=True, slots=True)
class SetDifferentialResponse:
    TYPE: ClassVar[CommandType] = CommandType.SET_DIFFERENTIAL
    header: int
    error: int

    def __post_init__(self) -> None:
        _response("SetDifferentialResponse", self.header, self.error)


@dataclass(frozen=True, slots=True)
class AddWaypointResponse:
    TYPE: ClassVar[CommandType] = CommandType.ADD_WAYPOINT
    header: int
    error: int

    def __post_init__(self) -> None:
        _response("AddWaypointResponse", self.header, self.error)


@dataclass(frozen=True, slots=True)
class ClearWaypointsResponse:
    TYPE: ClassVar[CommandType] = CommandType.CLEAR_WAYPOINTS
    header: int
    error: int

    def __post_init__(self) -> None:
        _response("ClearWaypointsResponse", self.header, self.error)


@dataclass(frozen=True, slots=True)
class GetWaypointsResponse:
    """The effective `from_index`/`to_index` and the waypoints as (lat_deg, lon_deg) pairs."""

    TYPE: ClassVar[CommandType] = CommandType.GET_WAYPOINTS
    header: int
    from_index: int
    to_index: int
    waypoints: tuple[tuple[float, float], ...]
    error: int

    def __post_init__(self) -> None:
        owner = "GetWaypointsResponse"
        _response(owner, self.header, self.error)
        _int(owner, "from_index", self.from_index, 8)
        _int(owner, "to_index", self.to_index, 8)
        if len(self.waypoints) > MAX_WAYPOINTS_IN_RESPONSE:
            raise ValueError(
                f"{owner} carries {len(self.waypoints)} waypoints,"
                f" above {MAX_WAYPOINTS_IN_RESPONSE}"
            )
        points: list[tuple[float, float]] = []
        for i, point in enumerate(self.waypoints):
            if len(point) != 2:
                raise ValueError(f"{owner}.waypoints[{i}] = {point!r} is not a (lat, lon) pair")
            lat, lon = point
            for v in (lat, lon):
                if isinstance(v, bool) or not isinstance(v, int | float):
                    raise ValueError(f"{owner}.waypoints[{i}] holds {v!r}, not a float")
            points.append((float(lat), float(lon)))
        object.__setattr__(self, "waypoints", tuple(points))


Response = (
    SubscribeResponse
    | CancelResponse
    | SetModeResponse
    | GetModeResponse
    | AbortResponse
    | SetDifferentialResponse
    | AddWaypointResponse
    | ClearWaypointsResponse
    | GetWaypointsResponse
)

# --------------------------------------------------------------------------- statuses (robot → MCC)


@dataclass(frozen=True, slots=True)
class GpsStatus:
    """The antenna's position as the receiver reports it (WGS-84 degrees)."""

    SENSOR: ClassVar[SensorId] = SensorId.GPS
    lat_deg: float
    lon_deg: float

    def __post_init__(self) -> None:
        _f64(self, "GpsStatus", "lat_deg")
        _f64(self, "GpsStatus", "lon_deg")


@dataclass(frozen=True, slots=True)
class MagnetometerStatus:
    """Calibrated, offset-corrected heading, degrees clockwise from true north."""

    SENSOR: ClassVar[SensorId] = SensorId.MAGNETOMETER
    heading_deg: float

    def __post_init__(self) -> None:
        _f64(self, "MagnetometerStatus", "heading_deg")


@dataclass(frozen=True, slots=True)
class BatteryStatus:
    """state: 0 charging, 1 charged, 2 ok, 3 critical (as the base reports); remaining, percent."""

    SENSOR: ClassVar[SensorId] = SensorId.BATTERY
    state: int
    remaining_percent: int

    def __post_init__(self) -> None:
        _int("BatteryStatus", "state", self.state, 8)
        _int("BatteryStatus", "remaining_percent", self.remaining_percent, 8)


@dataclass(frozen=True, slots=True)
class LocalisationStatus:
    """The base's odometry placed on the map: heading (deg CW from north), lat/lon, base flags."""

    SENSOR: ClassVar[SensorId] = SensorId.LOCALISATION
    theta_deg: float
    lat_deg: float
    lon_deg: float
    state: int

    def __post_init__(self) -> None:
        _f64(self, "LocalisationStatus", "theta_deg")
        _f64(self, "LocalisationStatus", "lat_deg")
        _f64(self, "LocalisationStatus", "lon_deg")
        _int("LocalisationStatus", "state", self.state, 32)


@dataclass(frozen=True, slots=True)
class DifferentialStatus:
    """Measured true linear (m/s) and angular (rad/s, CCW positive) speeds."""

    SENSOR: ClassVar[SensorId] = SensorId.DIFFERENTIAL
    linear_mps: float
    angular_radps: float

    def __post_init__(self) -> None:
        _f32(self, "DifferentialStatus", "linear_mps")
        _f32(self, "DifferentialStatus", "angular_radps")


@dataclass(frozen=True, slots=True)
class GuidanceStatus:
    """Mode, flags (GuidanceFlag), 0-based segment (0xFFFF none), xte (m, left +), distance (m)."""

    SENSOR: ClassVar[SensorId] = SensorId.GUIDANCE
    mode: int
    flags: int
    segment_index: int
    cross_track_m: float
    distance_to_target_m: float

    def __post_init__(self) -> None:
        _int("GuidanceStatus", "mode", self.mode, 8)
        _int("GuidanceStatus", "flags", self.flags, 8)
        _int("GuidanceStatus", "segment_index", self.segment_index, 16)
        _f32(self, "GuidanceStatus", "cross_track_m")
        _f32(self, "GuidanceStatus", "distance_to_target_m")


@dataclass(frozen=True, slots=True)
class PoseStatus:
    """Estimated centre of the vehicle: lat/lon, heading (deg CW from north), speed, fix, sats."""

    SENSOR: ClassVar[SensorId] = SensorId.POSE
    lat_deg: float
    lon_deg: float
    heading_deg: float
    speed_mps: float
    position_mode: int
    satellites: int

    def __post_init__(self) -> None:
        _f64(self, "PoseStatus", "lat_deg")
        _f64(self, "PoseStatus", "lon_deg")
        _f64(self, "PoseStatus", "heading_deg")
        _f32(self, "PoseStatus", "speed_mps")
        _int("PoseStatus", "position_mode", self.position_mode, 8)
        _int("PoseStatus", "satellites", self.satellites, 8)


@dataclass(frozen=True, slots=True)
class AimStatus:
    """The controller's current aiming point (WGS-84 degrees)."""

    SENSOR: ClassVar[SensorId] = SensorId.AIM
    lat_deg: float
    lon_deg: float

    def __post_init__(self) -> None:
        _f64(self, "AimStatus", "lat_deg")
        _f64(self, "AimStatus", "lon_deg")


@dataclass(frozen=True, slots=True)
class DiagnosticsStatus:
    """(v1.1) The chain's health: GPS latency (s), robot clock − GPS time (s, ±43200, NaN until
    settled), RTCM correction age (s, NaN when none), the lever arm in use (m, x forward, y left),
    the learnt yaw-rate and speed scales, flags (DiagnosticsFlag) and the suspect code."""

    SENSOR: ClassVar[SensorId] = SensorId.DIAGNOSTICS
    gps_latency_s: float
    clock_offset_s: float
    correction_age_s: float
    antenna_x_m: float
    antenna_y_m: float
    yaw_rate_scale: float
    speed_scale: float
    flags: int
    suspect: int

    def __post_init__(self) -> None:
        owner = "DiagnosticsStatus"
        for name in (
            "gps_latency_s",
            "clock_offset_s",
            "correction_age_s",
            "antenna_x_m",
            "antenna_y_m",
            "yaw_rate_scale",
            "speed_scale",
        ):
            _f32(self, owner, name)
        _int(owner, "flags", self.flags, 8)
        _int(owner, "suspect", self.suspect, 8)


Status = (
    GpsStatus
    | MagnetometerStatus
    | BatteryStatus
    | LocalisationStatus
    | DifferentialStatus
    | GuidanceStatus
    | PoseStatus
    | AimStatus
    | DiagnosticsStatus
)

STATUS_CLASSES: dict[SensorId, type[Status]] = {
    cls.SENSOR: cls
    for cls in (
        GpsStatus,
        MagnetometerStatus,
        BatteryStatus,
        LocalisationStatus,
        DifferentialStatus,
        GuidanceStatus,
        PoseStatus,
        AimStatus,
        DiagnosticsStatus,
    )
}

# --------------------------------------------------------------------------- system error


@dataclass(frozen=True, slots=True)
class SystemErrorPacket:
    """`[0x00][code]`, sent to every connected client (see SystemErrorCode)."""

    code: int

    def __post_init__(self) -> None:
        _int("SystemErrorPacket", "code", self.code, 8)


RobotPacket = Response | Status | SystemErrorPacket
Packet = Request | RobotPacket

#: The response class answering each request class.
RESPONSE_FOR: dict[type[Request], type[Response]] = {
    Subscribe: SubscribeResponse,
    Cancel: CancelResponse,
    SetMode: SetModeResponse,
    GetMode: GetModeResponse,
    Abort: AbortResponse,
    SetDifferential: SetDifferentialResponse,
    AddWaypoint: AddWaypointResponse,
    ClearWaypoints: ClearWaypointsResponse,
    GetWaypoints: GetWaypointsResponse,
}
