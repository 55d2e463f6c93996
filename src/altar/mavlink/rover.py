"""The robot's MAVLink identity: an ArduPilot-compatible rover (Rover's mode numbers)."""

from __future__ import annotations

ROVER_MANUAL = 0
ROVER_HOLD = 4
ROVER_AUTO = 10
SUPPORTED_MODES = (ROVER_MANUAL, ROVER_HOLD, ROVER_AUTO)
#: param2 of MAV_CMD_COMPONENT_ARM_DISARM that forces a disarm (ArduPilot's magic number).
FORCE_DISARM = 21196
#: PROTOCOL_VERSION (id 300) is not in pymavlink 2.4.50's dialects: encoded by protocol_version.py.
PROTOCOL_VERSION_ID = 300
