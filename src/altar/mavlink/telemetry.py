"""The MAVLink messages the robot sends, built from what the robot reports (sans-IO).

HEARTBEAT, SYS_STATUS, GLOBAL_POSITION_INT, GPS_RAW_INT, ATTITUDE, BATTERY_STATUS, HOME_POSITION,
EXTENDED_SYS_STATE, MISSION_CURRENT, AUTOPILOT_VERSION and PROTOCOL_VERSION: each from the robot
interface's latest samples at the robot time it is asked, None when there is nothing fresh.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from pymavlink.dialects.v20 import common as mav

from altar.mavlink.rover import PROTOCOL_VERSION_ID, ROVER_AUTO, ROVER_MANUAL
from altar.protocol import (
    BatteryStatus,
    DifferentialStatus,
    GuidanceFlag,
    GuidanceStatus,
    PoseStatus,
    SensorId,
)
from altar.server import RobotInterface, Sample

CAPABILITIES = (
    mav.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | mav.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | mav.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    | mav.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
)

_SENSORS_PRESENT = (
    mav.MAV_SYS_STATUS_SENSOR_GPS
    | mav.MAV_SYS_STATUS_SENSOR_3D_MAG
    | mav.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    | mav.MAV_SYS_STATUS_AHRS
    | mav.MAV_SYS_STATUS_SENSOR_BATTERY
    | mav.MAV_SYS_STATUS_PREARM_CHECK
)

_GPS_FIX_TYPE = {
    0: mav.GPS_FIX_TYPE_3D_FIX,
    1: mav.GPS_FIX_TYPE_DGPS,
    2: mav.GPS_FIX_TYPE_RTK_FLOAT,
    3: mav.GPS_FIX_TYPE_RTK_FIXED,
}

_UINT16_UNKNOWN = 65535


def _deg_e7(value_deg: float) -> int:
    return round(value_deg * 1e7)


def latest_guidance(robot: RobotInterface) -> GuidanceStatus | None:
    s = robot.latest(SensorId.GUIDANCE)
    return s.status if s is not None and isinstance(s.status, GuidanceStatus) else None


def latest_pose(robot: RobotInterface) -> tuple[Sample, PoseStatus] | None:
    s = robot.latest(SensorId.POSE)
    if s is None or not isinstance(s.status, PoseStatus):
        return None
    return s, s.status


class Telemetry:
    """The builders, over the robot and the vehicle's own state (mode, arming, home, cursor)."""

    def __init__(
        self,
        robot: Any,
        *,
        sysid: int,
        rover_mode: Callable[[], int],
        armed: Callable[[], bool],
        home: Callable[[], tuple[float, float]],
        current_seq: Callable[[], int],
        protocol_version: Callable[[], Any] | None = None,
    ) -> None:
        self.robot = robot
        self.sysid = sysid
        self._rover_mode = rover_mode
        self._armed = armed
        self._home = home
        self._current_seq = current_seq
        self._protocol_version = protocol_version

    def build(self, msgid: int, t_s: float) -> Any | None:
        """The message `msgid` now, None if there is nothing fresh to say."""
        boot_ms = int(t_s * 1000) & 0xFFFFFFFF
        if msgid == mav.MAVLINK_MSG_ID_HEARTBEAT:
            return self.heartbeat()
        if msgid == mav.MAVLINK_MSG_ID_SYS_STATUS:
            return self.sys_status(t_s)
        if msgid == mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT:
            pose = self._fresh_pose(t_s)
            if pose is None:
                return None
            p = pose
            hdg = math.radians(p.heading_deg)
            return mav.MAVLink_global_position_int_message(
                boot_ms,
                _deg_e7(p.lat_deg),
                _deg_e7(p.lon_deg),
                0,
                0,
                round(p.speed_mps * math.cos(hdg) * 100),
                round(p.speed_mps * math.sin(hdg) * 100),
                0,
                round(p.heading_deg * 100) % 36000,
            )
        if msgid == mav.MAVLINK_MSG_ID_GPS_RAW_INT:
            g = self.robot.gps_fix()
            if g is None:
                return mav.MAVLink_gps_raw_int_message(
                    int(t_s * 1e6), mav.GPS_FIX_TYPE_NO_GPS, 0, 0, 0, *([_UINT16_UNKNOWN] * 4), 0
                )
            return mav.MAVLink_gps_raw_int_message(
                int(g.t_rx_s * 1e6),  # time since boot: the robot clock at reception
                _GPS_FIX_TYPE.get(g.position_mode, mav.GPS_FIX_TYPE_NO_FIX),
                _deg_e7(g.lat_deg),
                _deg_e7(g.lon_deg),
                0,
                _UINT16_UNKNOWN,
                _UINT16_UNKNOWN,
                round(g.speed_mps * 100),
                round(g.course_deg * 100) % 36000,
                g.satellites,
            )
        if msgid == mav.MAVLINK_MSG_ID_ATTITUDE:
            pose = self._fresh_pose(t_s)
            if pose is None:
                return None
            yaw = math.remainder(math.radians(pose.heading_deg), math.tau)
            yaw_rate = 0.0
            d = self.robot.latest(SensorId.DIFFERENTIAL)
            if d is not None and isinstance(d.status, DifferentialStatus):
                yaw_rate = -d.status.angular_radps  # NED: positive clockwise
            return mav.MAVLink_attitude_message(boot_ms, 0.0, 0.0, yaw, 0.0, 0.0, yaw_rate)
        if msgid == mav.MAVLINK_MSG_ID_BATTERY_STATUS:
            b = self.robot.latest(SensorId.BATTERY)
            pct = (
                b.status.remaining_percent
                if b is not None and isinstance(b.status, BatteryStatus)
                else -1
            )
            return mav.MAVLink_battery_status_message(
                0, 0, 0, 32767, [_UINT16_UNKNOWN] * 10, -1, -1, -1, pct
            )
        if msgid == mav.MAVLINK_MSG_ID_HOME_POSITION:
            lat, lon = self._home()
            return mav.MAVLink_home_position_message(
                _deg_e7(lat), _deg_e7(lon), 0, 0.0, 0.0, 0.0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0
            )
        if msgid == mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE:
            return mav.MAVLink_extended_sys_state_message(
                mav.MAV_VTOL_STATE_UNDEFINED, mav.MAV_LANDED_STATE_ON_GROUND
            )
        if msgid == mav.MAVLINK_MSG_ID_MISSION_CURRENT:
            return self.mission_current()
        if msgid == mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            return mav.MAVLink_autopilot_version_message(
                CAPABILITIES, 0, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, self.sysid
            )
        if msgid == PROTOCOL_VERSION_ID and self._protocol_version is not None:
            return self._protocol_version()
        return None

    def _fresh_pose(self, t_s: float) -> PoseStatus | None:
        pose = latest_pose(self.robot)
        if pose is None or t_s - pose[0].t_s > pose[0].max_age_s:
            return None
        return pose[1]

    def heartbeat(self) -> Any:
        mode = self._rover_mode()
        base = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if self._armed():
            base |= mav.MAV_MODE_FLAG_SAFETY_ARMED
        if mode == ROVER_AUTO:
            base |= mav.MAV_MODE_FLAG_AUTO_ENABLED | mav.MAV_MODE_FLAG_GUIDED_ENABLED
        elif mode == ROVER_MANUAL:
            base |= mav.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
        g = latest_guidance(self.robot)
        if g is not None and g.flags & GuidanceFlag.SAFETY_STOP:
            state = mav.MAV_STATE_CRITICAL
        elif self._armed():
            state = mav.MAV_STATE_ACTIVE
        else:
            state = mav.MAV_STATE_STANDBY
        return mav.MAVLink_heartbeat_message(
            mav.MAV_TYPE_GROUND_ROVER, mav.MAV_AUTOPILOT_ARDUPILOTMEGA, base, mode, state, 3
        )

    def health(self, t_s: float) -> int:
        """SYS_STATUS health bits: GPS (RTK fixed), compass (calibrated), position estimate,
        battery (not low), motors (no safety stop), pre-arm (all of these)."""
        g = latest_guidance(self.robot)
        flags = g.flags if g is not None else 0
        health = 0
        if flags & GuidanceFlag.RTK_FIXED:
            health |= mav.MAV_SYS_STATUS_SENSOR_GPS
        if flags & GuidanceFlag.HEADING_CALIBRATED:
            health |= mav.MAV_SYS_STATUS_SENSOR_3D_MAG
        if self._fresh_pose(t_s) is not None:
            health |= mav.MAV_SYS_STATUS_AHRS
        if not flags & GuidanceFlag.SAFETY_STOP:
            health |= mav.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
        b = self.robot.latest(SensorId.BATTERY)
        if b is not None and isinstance(b.status, BatteryStatus) and b.status.state != 3:
            health |= mav.MAV_SYS_STATUS_SENSOR_BATTERY
        ready = _SENSORS_PRESENT & ~mav.MAV_SYS_STATUS_PREARM_CHECK
        if health & ready == ready:
            health |= mav.MAV_SYS_STATUS_PREARM_CHECK
        return health

    def sys_status(self, t_s: float) -> Any:
        b = self.robot.latest(SensorId.BATTERY)
        pct = -1
        if b is not None and isinstance(b.status, BatteryStatus):
            pct = b.status.remaining_percent
        return mav.MAVLink_sys_status_message(
            _SENSORS_PRESENT,
            _SENSORS_PRESENT,
            self.health(t_s),
            0,
            _UINT16_UNKNOWN,
            -1,
            pct,
            0,
            0,
            0,
            0,
            0,
            0,
        )

    def mission_current(self) -> Any:
        n = len(self.robot.waypoints())
        state = mav.MISSION_STATE_NO_MISSION if n == 0 else mav.MISSION_STATE_NOT_STARTED
        g = latest_guidance(self.robot)
        if n and g is not None and g.flags & GuidanceFlag.ROUTE_ACTIVE:
            state = mav.MISSION_STATE_ACTIVE
        elif n and self.robot.cursor() >= n - 1:
            state = mav.MISSION_STATE_COMPLETE
        return mav.MAVLink_mission_current_message(self._current_seq(), n + 1 if n else 0, state)
