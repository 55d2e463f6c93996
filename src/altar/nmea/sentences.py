"""Typed, frozen sentence objects. SI units (m, m/s, s); angles in degrees as the devices send
them (compass convention: clockwise from true north); None where the device left a field empty.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum


class Fix(StrEnum):
    """Position quality normalised across POS, GGA, RMC and VTG (whose codes all differ)."""

    NONE = "none"
    AUTONOMOUS = "autonomous"
    DIFFERENTIAL = "differential"
    RTK_FLOAT = "rtk_float"
    RTK_FIXED = "rtk_fixed"
    ESTIMATED = "estimated"


def _check_finite(obj: object, *names: str) -> None:
    for name in names:
        value = getattr(obj, name)
        if value is not None and not math.isfinite(value):
            raise ValueError(f"{type(obj).__name__}.{name} must be finite, got {value!r}")


def _check_latlon(lat: float | None, lon: float | None) -> None:
    if (lat is None) != (lon is None):
        raise ValueError(f"latitude {lat!r} and longitude {lon!r} must both be set or both None")
    if lat is not None and not -90.0 <= lat <= 90.0:
        raise ValueError(f"latitude {lat!r} is outside ±90°")
    if lon is not None and not -180.0 <= lon <= 180.0:
        raise ValueError(f"longitude {lon!r} is outside ±180°")


@dataclass(frozen=True, slots=True)
class PashrPos:
    """Ashtech `$PASHR,POS` (MB100 manual p.125): all 17 fields.

    `mode` is the raw position-mode code (0 autonomous, 1 differential, 2 RTK float,
    3 RTK fixed, 5 extrapolated); `fix` its normalised meaning. Altitude is above the WGS-84
    ellipsoid. Speed was sent in knots and vertical velocity in dm/s; both are m/s here.
    """

    mode: int | None
    fix: Fix
    satellites: int | None
    utc_s: float | None
    lat_deg: float | None
    lon_deg: float | None
    alt_ellipsoid_m: float | None
    correction_age_s: float | None
    course_deg: float | None
    speed_mps: float | None
    vertical_speed_mps: float | None
    pdop: float | None
    hdop: float | None
    vdop: float | None
    tdop: float | None
    firmware: str | None

    def __post_init__(self) -> None:
        _check_latlon(self.lat_deg, self.lon_deg)
        _check_finite(
            self,
            "alt_ellipsoid_m",
            "correction_age_s",
            "course_deg",
            "speed_mps",
            "vertical_speed_mps",
            "pdop",
            "hdop",
            "vdop",
            "tdop",
        )


@dataclass(frozen=True, slots=True)
class Gga:
    """`$--GGA` fix data. `quality` is the raw code (4 RTK fixed, 5 RTK float); altitude MSL."""

    talker: str
    utc_s: float | None
    lat_deg: float | None
    lon_deg: float | None
    quality: int | None
    fix: Fix
    satellites: int | None
    hdop: float | None
    alt_msl_m: float | None
    geoid_separation_m: float | None
    correction_age_s: float | None
    station_id: str | None

    def __post_init__(self) -> None:
        _check_latlon(self.lat_deg, self.lon_deg)
        _check_finite(self, "hdop", "alt_msl_m", "geoid_separation_m", "correction_age_s")


@dataclass(frozen=True, slots=True)
class Rmc:
    """`$--RMC` recommended minimum data; `mode` is the NMEA 2.3 mode letter when present."""

    talker: str
    utc_s: float | None
    valid: bool
    lat_deg: float | None
    lon_deg: float | None
    speed_mps: float | None
    course_deg: float | None
    date: str | None  # ISO yyyy-mm-dd
    magnetic_variation_deg: float | None  # east positive
    mode: str | None
    fix: Fix

    def __post_init__(self) -> None:
        _check_latlon(self.lat_deg, self.lon_deg)
        _check_finite(self, "speed_mps", "course_deg", "magnetic_variation_deg")


@dataclass(frozen=True, slots=True)
class Vtg:
    """`$--VTG` course and speed over ground."""

    talker: str
    course_deg: float | None
    course_magnetic_deg: float | None
    speed_mps: float | None
    mode: str | None
    fix: Fix

    def __post_init__(self) -> None:
        _check_finite(self, "course_deg", "course_magnetic_deg", "speed_mps")


@dataclass(frozen=True, slots=True)
class Hdt:
    """`$--HDT` true heading (the OS5000 sends it as `$HCHDT` in output format 4)."""

    talker: str
    heading_deg: float | None

    def __post_init__(self) -> None:
        _check_finite(self, "heading_deg")


@dataclass(frozen=True, slots=True)
class PashrReply:
    """Any other `$PASHR,<name>,…` reply: ACK, NAK, SKP, PRT… with its raw fields."""

    name: str
    fields: tuple[str, ...]


@dataclass(frozen=True, slots=True)
class Ohpr:
    """OS5000 `$OHPR` (output format 2). Only the fields selected by the mask are set.

    Headings and angles in degrees (heading clockwise from magnetic north, or true if the
    compass has a declination set); Mx/My/Mz in sensor units (mG only after `U` + calibration);
    accelerations in g; depth in feet.
    """

    heading_deg: float | None = None
    pitch_deg: float | None = None
    roll_deg: float | None = None
    temperature_c: float | None = None
    depth_ft: float | None = None
    mag_length: float | None = None
    mx: float | None = None
    my: float | None = None
    mz: float | None = None
    accel_length_g: float | None = None
    ax_g: float | None = None
    ay_g: float | None = None
    az_g: float | None = None
    gyro_x: float | None = None
    gyro_y: float | None = None

    def __post_init__(self) -> None:
        _check_finite(self, *OHPR_ATTRIBUTES)


#: The attribute names of Ohpr, in the device's fixed output order.
OHPR_ATTRIBUTES: tuple[str, ...] = (
    "heading_deg",
    "pitch_deg",
    "roll_deg",
    "temperature_c",
    "depth_ft",
    "mag_length",
    "mx",
    "my",
    "mz",
    "accel_length_g",
    "ax_g",
    "ay_g",
    "az_g",
    "gyro_x",
    "gyro_y",
)

Sentence = PashrPos | Gga | Rmc | Vtg | Hdt | PashrReply | Ohpr
