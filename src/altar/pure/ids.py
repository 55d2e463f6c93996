"""PURE protocol numbers: service IDs, action codes, header bytes, flags (device note §3–§8)."""

from __future__ import annotations

from enum import IntEnum, IntFlag

#: One low-level cycle of the robuBOX: timestamps and subscription periods count these (s).
TICK_S = 0.01

#: First byte of a status notification (server→client) and of a command (client→server).
STATUS_HEADER = 0xFF
#: First byte of an error telegram (server→client); its layout is undocumented.
ERROR_HEADER = 0x00
#: The header byte the manual shows in every request; a server echoes the request's own.
DEFAULT_REQUEST_HEADER = 0x01


class ServiceId(IntEnum):
    """Service IDs as the manual lists them (read the Directory to confirm them)."""

    DIRECTORY = 0
    NOTIFICATION = 1
    IOCARD = 2
    TELEMETER = 3
    BATTERY = 4
    LOCALIZATION = 5
    DIFFERENTIAL = 6


class Action(IntEnum):
    """Request action codes [M]."""

    GET = 0x00
    QUERY = 0x01
    REPLACE = 0x02
    INSERT = 0x04


class ErrorCode(IntEnum):
    """Response error byte. 0 is OK [M]; the others are [R]'s list, not confirmed on a RobuROC4."""

    OK = 0
    NO_SUCH_TARGET = 1
    ACTION_NOT_SUPPORTED = 2
    UNKNOWN_ACTION = 3
    INVALID_LENGTH = 4
    INVALID_DATA = 5


class BatteryState(IntEnum):
    """Battery status `State` byte (§8)."""

    CHARGING = 0
    CHARGED = 1  # full, still on the charger
    OK = 2
    CRITICAL = 3  # below the minimum operating percentage


class LocalizationFlag(IntFlag):
    """Localization `State` bits (§5)."""

    INVALID = 1 << 0
    METRIC = 1 << 1
    DECIMETRIC = 1 << 2
    CENTIMETRIC = 1 << 3
    PROPRIOCEPTIVE_INPUT = 1 << 4
    EXTEROCEPTIVE_INPUT = 1 << 5
    ERROR = 1 << 6


class IoType(IntEnum):
    """I/O kind in an IOCard description query (§6)."""

    AI = 0
    AO = 1
    DI = 2
    DO = 3
