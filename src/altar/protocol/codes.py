"""Numbers of the contract: headers, command types, sensor ids, error codes, modes."""

from __future__ import annotations

from enum import IntEnum

#: First byte of a packet.
SYSTEM_ERROR_HEADER = 0x00
STATUS_HEADER = 0xFF
#: Command headers (the MCC's command ids) are 0x01..0xFE.
MIN_COMMAND_HEADER = 0x01
MAX_COMMAND_HEADER = 0xFE

#: Get waypoints: a decoder refuses an N above this (the list capacity is at least this).
MAX_WAYPOINTS_IN_RESPONSE = 65_535
#: Subscription period limits, in 10 ms ticks.
MIN_PERIOD_TICKS = 1
MAX_PERIOD_TICKS = 6_667
TICK_S = 0.010
#: Set differential limits (true units): |linear| and |angular| above these answer 0x03.
MAX_LINEAR_MPS = 2.59
MAX_ANGULAR_RADPS = 3.51
#: Add waypoint limits: the UTM domain.
MIN_LAT_DEG = -80.0
MAX_LAT_DEG = 84.0
MIN_LON_DEG = -180.0
MAX_LON_DEG = 180.0


class CommandType(IntEnum):
    SUBSCRIBE = 0x01
    CANCEL = 0x02
    SET_MODE = 0x03
    GET_MODE = 0x04
    ABORT = 0x05
    SET_DIFFERENTIAL = 0x06
    ADD_WAYPOINT = 0x07
    CLEAR_WAYPOINTS = 0x08
    GET_WAYPOINTS = 0x09


class SensorId(IntEnum):
    IOCARD = 0x02
    TELEMETER = 0x03
    BATTERY = 0x04
    LOCALISATION = 0x05
    DIFFERENTIAL = 0x06
    GPS = 0x10
    MAGNETOMETER = 0x11
    GUIDANCE = 0x12
    POSE = 0x13
    AIM = 0x14
    #: (ext, v1.1) The chain's health: latency, clock offset, lever arm, learnt scales, suspect.
    DIAGNOSTICS = 0x15


#: Sensors the contract knows but v1 does not implement (subscribing answers 0x04).
NOT_IMPLEMENTED_SENSORS = frozenset({SensorId.IOCARD, SensorId.TELEMETER})

#: Command-line / JSON names of the implemented sensors.
SENSOR_NAMES: dict[SensorId, str] = {
    SensorId.GPS: "gps",
    SensorId.MAGNETOMETER: "magnetometer",
    SensorId.BATTERY: "battery",
    SensorId.LOCALISATION: "localisation",
    SensorId.DIFFERENTIAL: "differential",
    SensorId.GUIDANCE: "guidance",
    SensorId.POSE: "pose",
    SensorId.AIM: "aim",
    SensorId.DIAGNOSTICS: "diagnostics",
}
SENSORS_BY_NAME: dict[str, SensorId] = {name: sid for sid, name in SENSOR_NAMES.items()}


class ResponseCode(IntEnum):
    """The error byte that ends every response."""

    ACCEPTED = 0x00
    MALFORMED = 0x01
    UNKNOWN_SENSOR = 0x02
    OUT_OF_RANGE = 0x03
    NOT_SUPPORTED = 0x04
    REFUSED = 0x05
    LIST_FULL = 0x06


RESPONSE_MEANINGS: dict[int, str] = {
    0x00: "accepted",
    0x01: "malformed (a float is NaN or infinite)",
    0x02: "unknown sensor",
    0x03: "out of range",
    0x04: "not supported",
    0x05: "refused now",
    0x06: "list full",
}


class SystemErrorCode(IntEnum):
    BATTERY_LOW = 0x01
    VEHICLE_STUCK = 0x02
    GPS_LOST = 0x03
    RTK_LOST = 0x04
    HEADING_LOST = 0x05
    VEHICLE_LINK_LOST = 0x06
    UNKNOWN_COMMAND = 0x07
    SAFETY_STOP = 0x08
    #: (ext, v1.1) The runtime restarted from kept state; the robot stands in mode 2.
    RUNTIME_RESTARTED = 0x09
    #: (ext, v1.1) Configuration suspect: the suspected setting is in Diagnostics `suspect`.
    CONFIG_SUSPECT = 0x0A
    RECORDER_STOPPED = 0x0B  # v1.1 (ext): the flight recorder stopped; the robot keeps working
    RTK_CORRECTIONS_LOST = 0x0C  # v1.1


SYSTEM_ERROR_MEANINGS: dict[int, str] = {
    0x01: "battery low",
    0x02: "vehicle stuck",
    0x03: "GPS lost",
    0x04: "RTK lost",
    0x05: "heading lost",
    0x06: "vehicle link lost",
    0x07: "unknown command type or header from this client (connection closed)",
    0x08: "safety stop taken",
    0x09: "the runtime restarted; route, cursor and calibration kept; standing in mode 2",
    0x0A: "configuration suspect (see Diagnostics 'suspect')",
    0x0B: "recorder stopped (disk full or write error); the robot keeps working",
    0x0C: "RTK corrections lost (none forwarded for the configured timeout)",
}


class Mode(IntEnum):
    AUTO = 1
    MANUAL = 2
    CALIBRATE = 3


MODE_NAMES: dict[Mode, str] = {
    Mode.AUTO: "auto",
    Mode.MANUAL: "manual",
    Mode.CALIBRATE: "calibrate",
}
MODES_BY_NAME: dict[str, Mode] = {name: m for m, name in MODE_NAMES.items()}


class GuidanceFlag(IntEnum):
    """Bits of the Guidance status flags byte."""

    HEADING_CALIBRATED = 0x01
    RTK_FIXED = 0x02
    ROUTE_ACTIVE = 0x04
    SAFETY_STOP = 0x08
    HOLDS_CONTROL = 0x10
    #: (ext) The base's gamepad [A] is held: the base ignores the robot's commands.
    GAMEPAD_OVERRIDE = 0x20


class DiagnosticsFlag(IntEnum):
    """Bits of the Diagnostics status flags byte (v1.1)."""

    CONFIGURATION_SUSPECT = 0x01
    RECORDING = 0x02
    CORRECTIONS_FLOWING = 0x04
    CLOCK_SETTLED = 0x08
    LEVER_ARM_LEARNT = 0x10


#: Diagnostics `suspect`: the setting the chain suspects (0 none).
SUSPECT_NAMES: dict[int, str] = {
    0: "none",
    1: "antenna position",
    2: "wheel factor",
    3: "clock/latency",
    4: "compass calibration",
}


def suspect_meaning(code: int) -> str:
    return SUSPECT_NAMES.get(code, f"unknown suspect code {code}")


#: Guidance segment index when no segment is being driven.
NO_SEGMENT = 0xFFFF
#: Pose position mode when there is no fix.
NO_FIX = 255


def response_meaning(code: int) -> str:
    return RESPONSE_MEANINGS.get(code, f"unknown error code 0x{code:02X}")


def system_error_meaning(code: int) -> str:
    return SYSTEM_ERROR_MEANINGS.get(code, f"unknown system error 0x{code:02X}")
