"""Messages of the topics of table 6.2 (frozen, SI units) and the bus that carries them."""

from __future__ import annotations

from dataclasses import dataclass, field

from altar.control.failsafe import StopReason
from altar.runtime.bus import Topic


@dataclass(frozen=True, slots=True)
class GpsPosition:
    """GPSPosition: the antenna's fix (lat/lon degrees), speed, course, precision.

    Two clocks, never mixed here: the arrival on the ROBOT clock, and the fix's GPS time as the
    receiver stamped it. The chain's clock tracker relates them (docs/precision.md).
    """

    t_rx_s: float  # robot time of reception
    t_gps_s: float  # the fix's GPS time: UTC seconds of day from the sentence, [0, 86400)
    lat_deg: float
    lon_deg: float
    speed_mps: float
    course_deg: float  # clockwise from true north
    position_mode: int  # protocol numbering: 0 autonomous, 1 differential, 2 float, 3 fixed
    satellites: int


@dataclass(frozen=True, slots=True)
class Heading:
    """Heading: the compass's own heading field and the heading from calibrated raw Mx, My."""

    t_rx_s: float
    heading_deg: float | None  # the device's hhh.h field (clockwise from north)
    heading_mag_rad: float  # from calibrated Mx, My, internal convention, WITHOUT the offset
    mx: float
    my: float


@dataclass(frozen=True, slots=True)
class ControlMode:
    mode: int  # 1 auto, 2 manual, 3 calibration


@dataclass(frozen=True, slots=True)
class Roc4Velocity:
    """ROC4Velocity: speeds (true units) measured or commanded."""

    t_s: float
    v_mps: float
    omega_radps: float


@dataclass(frozen=True, slots=True)
class Roc4Battery:
    t_s: float
    state: int  # 0 charging, 1 charged, 2 ok, 3 critical
    remaining_pct: int


@dataclass(frozen=True, slots=True)
class Roc4Position:
    """ROC4Position: the base's own odometry pose (its frame, true metres) and flags."""

    t_s: float
    x_m: float
    y_m: float
    heading_rad: float
    state: int


@dataclass(frozen=True, slots=True)
class Roc4IoCard:
    """ROC4IO: the IOCard inputs the safety layer reads (bumpers, the gamepad's [A] button)."""

    t_s: float
    front_bumper: bool
    rear_bumper: bool
    gamepad_a: bool


@dataclass(frozen=True, slots=True)
class LineSegment:
    """LineSegment (table 6.4): start and end as lat/lon, and the next angle (−1: last)."""

    start_lat_deg: float
    start_lon_deg: float
    end_lat_deg: float
    end_lon_deg: float
    next_angle_rad: float
    index: int = -1

    @property
    def valid(self) -> bool:
        return self.index >= 0


INVALID_SEGMENT = LineSegment(0.0, 0.0, 0.0, 0.0, -1.0, -1)


@dataclass(frozen=True, slots=True)
class Waypoint:
    lat_deg: float
    lon_deg: float


@dataclass(frozen=True, slots=True)
class SystemError:
    """A system error for every MCC (protocol codes)."""

    t_s: float
    code: StopReason


@dataclass(slots=True)
class Topics:
    """Every topic of the runtime, by name."""

    gps_position: Topic[GpsPosition] = field(default_factory=lambda: Topic("GPSPosition"))
    heading: Topic[Heading] = field(default_factory=lambda: Topic("Heading"))
    control_mode: Topic[ControlMode] = field(default_factory=lambda: Topic("ControlMode"))
    velocity: Topic[Roc4Velocity] = field(default_factory=lambda: Topic("ROC4Velocity"))
    set_velocity: Topic[Roc4Velocity] = field(default_factory=lambda: Topic("ROC4SetVelocity"))
    battery: Topic[Roc4Battery] = field(default_factory=lambda: Topic("ROC4Battery"))
    position: Topic[Roc4Position] = field(default_factory=lambda: Topic("ROC4Position"))
    iocard: Topic[Roc4IoCard] = field(default_factory=lambda: Topic("ROC4IO"))
    line_segment: Topic[LineSegment] = field(default_factory=lambda: Topic("LineSegment"))
    waypoint: Topic[Waypoint] = field(default_factory=lambda: Topic("Waypoint"))
    system_error: Topic[SystemError] = field(default_factory=lambda: Topic("SystemError"))
