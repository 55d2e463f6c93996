"""The MAVLink vehicle, sans-IO: decoded messages and times in, messages to send out.

The robot presents itself as an ArduPilot-compatible rover (MAV_AUTOPILOT_ARDUPILOTMEGA,
MAV_TYPE_GROUND_ROVER, Rover's modes MANUAL 0 / HOLD 4 / AUTO 10, mission item 0 = home). Every
rule shared with the ALTAR protocol — who holds control, link loss, arming — is asked of the
`MissionSession`; every state change goes through the same robot interface the MCC server uses.

A ground station is (sysid, compid, link); its link is lost when no HEARTBEAT comes from it for
the session's link timeout. Streams are per link, on the robot clock's ticks (as the MCC server's
statuses). Nothing here reads a clock or a socket: `receive` and `tick` are given the tick, the
wall time and the robot time, and return `Send`s for the shell to encode.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Hashable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

from pymavlink.dialects.v20 import common as mav

from altar.mavlink.params import ParamError, ParamTable
from altar.mission.session import MissionSession
from altar.protocol import (
    BatteryStatus,
    DifferentialStatus,
    GuidanceFlag,
    GuidanceStatus,
    Mode,
    PoseStatus,
    SensorId,
)
from altar.protocol.codes import MAX_LAT_DEG, MAX_LON_DEG, MIN_LAT_DEG, MIN_LON_DEG, TICK_S
from altar.rtk.fragments import RtcmReassembler
from altar.runtime.topics import GpsPosition
from altar.server import Outcome, RobotInterface, Sample

log = logging.getLogger(__name__)

# --- identity ------------------------------------------------------------------------------
ROVER_MANUAL = 0
ROVER_HOLD = 4
ROVER_AUTO = 10
SUPPORTED_MODES = (ROVER_MANUAL, ROVER_HOLD, ROVER_AUTO)
#: param2 of MAV_CMD_COMPONENT_ARM_DISARM that forces a disarm (ArduPilot's magic number).
FORCE_DISARM = 21196
CAPABILITIES = (
    mav.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | mav.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | mav.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    | mav.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
)
#: PROTOCOL_VERSION (id 300) is not in pymavlink 2.4.50's dialects: encoded by protocol_version.py.
PROTOCOL_VERSION_ID = 300

# --- streams -------------------------------------------------------------------------------
DEFAULT_RATES_HZ: dict[int, float] = {
    mav.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    mav.MAVLINK_MSG_ID_SYS_STATUS: 1.0,
    mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 5.0,
    mav.MAVLINK_MSG_ID_GPS_RAW_INT: 2.0,
    mav.MAVLINK_MSG_ID_ATTITUDE: 5.0,
    mav.MAVLINK_MSG_ID_BATTERY_STATUS: 0.5,
}
#: What REQUEST_MESSAGE and SET_MESSAGE_INTERVAL may name.
STREAMABLE = (
    *DEFAULT_RATES_HZ,
    mav.MAVLINK_MSG_ID_HOME_POSITION,
    mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE,
    mav.MAVLINK_MSG_ID_MISSION_CURRENT,
)
REQUESTABLE = (*STREAMABLE, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION, PROTOCOL_VERSION_ID)

# --- missions ------------------------------------------------------------------------------
#: A missing mission item is asked for again after this many wall seconds, this many times.
UPLOAD_RETRY_S = 1.0
UPLOAD_RETRIES = 5
GLOBAL_FRAMES = frozenset(
    {
        mav.MAV_FRAME_GLOBAL,
        mav.MAV_FRAME_GLOBAL_INT,
        mav.MAV_FRAME_GLOBAL_RELATIVE_ALT,
        mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        mav.MAV_FRAME_GLOBAL_TERRAIN_ALT,
        mav.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
    }
)
_ADD_REFUSED_TO_MISSION = {0x03: mav.MAV_MISSION_INVALID_PARAM5_X, 0x06: mav.MAV_MISSION_NO_SPACE}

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


class MavRobot(RobotInterface, Protocol):
    """What the MAVLink vehicle needs beyond the MCC server's robot interface."""

    def gps_fix(self) -> GpsPosition | None:
        """The antenna's latest fix (for GPS_RAW_INT), None before the first."""
        ...

    def cursor(self) -> int:
        """The route cursor: the index of the active segment's start waypoint."""
        ...

    def select_segment(self, index: int) -> None:
        """Put the cursor on segment `index` (clamped to the route)."""
        ...


@dataclass(frozen=True, slots=True)
class Send:
    """A message for one link (the shell packs it with that link's codec and signing)."""

    link: Hashable
    msg: Any


@dataclass(slots=True)
class _Upload:
    count: int
    items: list[tuple[float, float]]
    next_seq: int
    int_items: bool
    asked_wall_s: float
    retries: int = 0


GcsKey = tuple[str, int, int, Hashable]


def _link_key(link: Hashable) -> tuple[str, Hashable]:
    return ("link", link)


def _text(value: Any) -> str:
    if isinstance(value, bytes):
        return value.split(b"\0", 1)[0].decode("ascii", "replace")
    return str(value).split("\0", 1)[0]


def _deg_e7(value_deg: float) -> int:
    return round(value_deg * 1e7)


class MavlinkVehicle:
    """The endpoint's logic. `add_link` each link, then `receive` and `tick`."""

    def __init__(
        self,
        robot: MavRobot,
        session: MissionSession,
        *,
        params: ParamTable | None = None,
        sysid: int = 1,
        compid: int = mav.MAV_COMP_ID_AUTOPILOT1,
        max_linear_mps: float,
        max_angular_radps: float,
        on_protocol_version: Callable[[], Any] | None = None,
        on_rtcm: Callable[[bytes], object] | None = None,
    ) -> None:
        if not 1 <= sysid <= 255:
            raise ValueError(f"sysid {sysid!r} is not in 1..255")
        self.robot = robot
        self.session = session
        self.params = params if params is not None else ParamTable([])
        self.sysid = sysid
        self.compid = compid
        self.max_linear_mps = max_linear_mps
        self.max_angular_radps = max_angular_radps
        self._protocol_version = on_protocol_version
        #: RTCM reassembled from GPS_RTCM_DATA goes here (the runtime's forwarder).
        self._on_rtcm = on_rtcm
        self._rtcm: dict[GcsKey, RtcmReassembler] = {}
        self._links: list[Hashable] = []
        self._uploads: dict[GcsKey, _Upload] = {}
        #: In ALTAR's mode 2, the rover mode reported: HOLD (standing) unless MANUAL was asked.
        self._manual_selected = False
        self._home: tuple[float, float] | None = None
        self._last_cursor: int | None = None
        self._last_current: int | None = None
        self.manual_ignored = 0
        self._text_id = 0
        self.ignored_messages = 0

    # --- links ----------------------------------------------------------------------------
    def add_link(self, link: Hashable, tick: int, wall_s: float) -> None:
        if link in self._links:
            return
        self._links.append(link)
        key = _link_key(link)
        self.session.join(key, tick, wall_s)
        for msgid, hz in DEFAULT_RATES_HZ.items():
            self.session.subscribe(key, msgid, _period_ticks(1.0 / hz), tick)

    def remove_link(self, link: Hashable) -> None:
        if link not in self._links:
            return
        self._links.remove(link)
        self.session.leave(_link_key(link))
        for gcs in self.ground_stations():
            if gcs[3] == link:
                self._forget_gcs(gcs)

    @property
    def links(self) -> list[Hashable]:
        return list(self._links)

    def ground_stations(self) -> list[GcsKey]:
        return [g for g in self.session.clients() if _is_gcs(g)]  # type: ignore[misc]

    def _forget_gcs(self, gcs: GcsKey) -> None:
        self.session.leave(gcs)
        self._uploads.pop(gcs, None)
        self._rtcm.pop(gcs, None)

    # --- the rover's view of the robot ----------------------------------------------------
    def rover_mode(self) -> int:
        mode = self.robot.mode()
        if mode == Mode.AUTO:
            return ROVER_AUTO
        if mode == Mode.MANUAL and not self._manual_selected:
            return ROVER_HOLD
        return ROVER_MANUAL  # manual driving, or ALTAR's calibration mode (driven by hand)

    def _guidance(self) -> GuidanceStatus | None:
        s = self.robot.latest(SensorId.GUIDANCE)
        return s.status if s is not None and isinstance(s.status, GuidanceStatus) else None

    def _pose(self) -> tuple[Sample, PoseStatus] | None:
        s = self.robot.latest(SensorId.POSE)
        if s is None or not isinstance(s.status, PoseStatus):
            return None
        return s, s.status

    def mission_items(self) -> list[tuple[float, float]]:
        """Item 0 (home), then the robot's route after its merge."""
        home = self._home_or_origin()
        return [home, *self.robot.waypoints()]

    def _home_or_origin(self) -> tuple[float, float]:
        if self._home is not None:
            return self._home
        points = self.robot.waypoints()
        return points[0] if points else (0.0, 0.0)

    def current_seq(self) -> int:
        """MISSION_CURRENT: the item driven to (the active segment's end), the last item once
        the route is finished, 0 without a route."""
        n = len(self.robot.waypoints())
        if n == 0:
            return 0
        return min(self.robot.cursor() + 2, n)

    # --- input ----------------------------------------------------------------------------
    def receive(self, link: Hashable, msg: Any, tick: int, wall_s: float, t_s: float) -> list[Send]:
        """One decoded message from `link`."""
        src_sys, src_comp = msg.get_srcSystem(), msg.get_srcComponent()
        if src_sys == self.sysid:
            return []  # our own frames echoed back (a broadcast link)
        target = getattr(msg, "target_system", 0)
        if target not in (0, self.sysid):
            return []
        self.add_link(link, tick, wall_s)
        gcs: GcsKey = ("gcs", src_sys, src_comp, link)
        self.session.join(gcs, tick, wall_s)
        kind = msg.get_type()
        if kind == "HEARTBEAT":
            self.session.heard(gcs, wall_s)
            return []
        handler = _HANDLERS.get(kind)
        if handler is None:
            self.ignored_messages += 1
            return []
        out: list[Send] = handler(self, gcs, msg, tick, wall_s, t_s)
        return out

    # --- periodic -------------------------------------------------------------------------
    def tick(self, tick: int, wall_s: float, t_s: float) -> list[Send]:
        out: list[Send] = []
        for gcs in self.ground_stations():
            last = self.session.last_heard_wall_s(gcs)
            if last is not None and wall_s - last > self.session.link_timeout_s:
                log.info("MAVLink ground station %s:%s silent: forgotten", gcs[1], gcs[2])
                self._forget_gcs(gcs)
        out += self._retry_uploads(wall_s)
        if self.robot.mode() != Mode.MANUAL:
            self._manual_selected = False
        if self._home is None:
            pose = self._pose()
            if pose is not None:
                self._home = (pose[1].lat_deg, pose[1].lon_deg)
        out += self._mission_events()
        burst = 1
        for link in self._links:
            for msgid, _n in self.session.due(_link_key(link), tick, burst):
                assert isinstance(msgid, int)
                msg = self.build(msgid, t_s)
                if msg is not None:
                    out.append(Send(link, msg))
        return out

    def system_error(self, code: int, name: str) -> list[Send]:
        """A system error or alert, by name, to every link."""
        severity = mav.MAV_SEVERITY_CRITICAL if code == 0x08 else mav.MAV_SEVERITY_WARNING
        out: list[Send] = []
        for msg in self._statustexts(severity, f"ALTAR 0x{code:02X} {name}"):
            out += self._broadcast(msg)
        return out

    def _broadcast(self, msg: Any) -> list[Send]:
        return [Send(link, msg) for link in self._links]

    def _mission_events(self) -> list[Send]:
        out: list[Send] = []
        cursor = self.robot.cursor()
        if self._last_cursor is not None and cursor > self._last_cursor:
            for c in range(self._last_cursor + 1, cursor + 1):
                out += self._broadcast(mav.MAVLink_mission_item_reached_message(c + 1))
        self._last_cursor = cursor
        current = self.current_seq()
        if current != self._last_current:
            self._last_current = current
            out += self._broadcast(self._mission_current())
        return out

    # --- message builders -----------------------------------------------------------------
    def build(self, msgid: int, t_s: float) -> Any | None:
        """The message `msgid` now, None if there is nothing fresh to say."""
        boot_ms = int(t_s * 1000) & 0xFFFFFFFF
        if msgid == mav.MAVLINK_MSG_ID_HEARTBEAT:
            return self._heartbeat()
        if msgid == mav.MAVLINK_MSG_ID_SYS_STATUS:
            return self._sys_status(t_s)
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
            lat, lon = self._home_or_origin()
            return mav.MAVLink_home_position_message(
                _deg_e7(lat), _deg_e7(lon), 0, 0.0, 0.0, 0.0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0
            )
        if msgid == mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE:
            return mav.MAVLink_extended_sys_state_message(
                mav.MAV_VTOL_STATE_UNDEFINED, mav.MAV_LANDED_STATE_ON_GROUND
            )
        if msgid == mav.MAVLINK_MSG_ID_MISSION_CURRENT:
            return self._mission_current()
        if msgid == mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            return mav.MAVLink_autopilot_version_message(
                CAPABILITIES, 0, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, self.sysid
            )
        if msgid == PROTOCOL_VERSION_ID and self._protocol_version is not None:
            return self._protocol_version()
        return None

    def _fresh_pose(self, t_s: float) -> PoseStatus | None:
        pose = self._pose()
        if pose is None or t_s - pose[0].t_s > pose[0].max_age_s:
            return None
        return pose[1]

    def _heartbeat(self) -> Any:
        mode = self.rover_mode()
        base = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if self.session.armed:
            base |= mav.MAV_MODE_FLAG_SAFETY_ARMED
        if mode == ROVER_AUTO:
            base |= mav.MAV_MODE_FLAG_AUTO_ENABLED | mav.MAV_MODE_FLAG_GUIDED_ENABLED
        elif mode == ROVER_MANUAL:
            base |= mav.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
        g = self._guidance()
        if g is not None and g.flags & GuidanceFlag.SAFETY_STOP:
            state = mav.MAV_STATE_CRITICAL
        elif self.session.armed:
            state = mav.MAV_STATE_ACTIVE
        else:
            state = mav.MAV_STATE_STANDBY
        return mav.MAVLink_heartbeat_message(
            mav.MAV_TYPE_GROUND_ROVER, mav.MAV_AUTOPILOT_ARDUPILOTMEGA, base, mode, state, 3
        )

    def health(self, t_s: float) -> int:
        """SYS_STATUS health bits: GPS (RTK fixed), compass (calibrated), position estimate,
        battery (not low), motors (no safety stop), pre-arm (all of these)."""
        g = self._guidance()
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

    def _sys_status(self, t_s: float) -> Any:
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

    def _mission_current(self) -> Any:
        n = len(self.robot.waypoints())
        state = mav.MISSION_STATE_NO_MISSION if n == 0 else mav.MISSION_STATE_NOT_STARTED
        g = self._guidance()
        if n and g is not None and g.flags & GuidanceFlag.ROUTE_ACTIVE:
            state = mav.MISSION_STATE_ACTIVE
        elif n and self.robot.cursor() >= n - 1:
            state = mav.MISSION_STATE_COMPLETE
        return mav.MAVLink_mission_current_message(self.current_seq(), n + 1 if n else 0, state)

    # --- commands -------------------------------------------------------------------------
    def _ack(self, gcs: GcsKey, command: int, result: int) -> Send:
        return Send(gcs[3], mav.MAVLink_command_ack_message(command, result, 0, 0, gcs[1], gcs[2]))

    def _refuse_text(self, gcs: GcsKey, text: str) -> list[Send]:
        return [Send(gcs[3], m) for m in self._statustexts(mav.MAV_SEVERITY_WARNING, text)]

    def _statustexts(self, severity: int, text: str) -> list[Any]:
        """STATUSTEXT holds 50 characters: a longer text goes in chunks of one id (MAVLink 2)."""
        data = text.encode("ascii", "replace")
        if len(data) <= 50:
            return [mav.MAVLink_statustext_message(severity, data)]
        self._text_id = self._text_id % 65535 + 1
        chunks = [data[i : i + 50] for i in range(0, len(data), 50)]
        return [
            mav.MAVLink_statustext_message(severity, c, self._text_id, n)
            for n, c in enumerate(chunks)
        ]

    def _command(self, gcs: GcsKey, msg: Any, tick: int, wall_s: float, t_s: float) -> list[Send]:
        cmd = int(msg.command)
        p = (float(msg.param1), float(msg.param2), float(msg.param3), float(msg.param4))
        out: list[Send] = []
        result = mav.MAV_RESULT_UNSUPPORTED
        why = ""
        if cmd == mav.MAV_CMD_MISSION_START and not math.isfinite(p[0]):
            p = (0.0, *p[1:])  # unused parameters may come as NaN: "from the cursor"
        used = _FINITE_PARAMS.get(cmd, 0)
        if not all(math.isfinite(x) and abs(x) < 2**31 for x in p[:used]):
            out.append(self._ack(gcs, cmd, mav.MAV_RESULT_DENIED))
            out += self._refuse_text(gcs, f"command {cmd}: parameters 1–{used} must be finite")
            return out
        if cmd == mav.MAV_CMD_COMPONENT_ARM_DISARM:
            result, why = self._arm_disarm(gcs, p[0], p[1])
        elif cmd == mav.MAV_CMD_DO_FLIGHTTERMINATION:
            if p[0] > 0.5:
                self._abort()
            result = mav.MAV_RESULT_ACCEPTED
        elif cmd == mav.MAV_CMD_DO_SET_MODE:
            if not int(p[0]) & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
                result, why = mav.MAV_RESULT_UNSUPPORTED, "only custom (Rover) modes"
            else:
                result, why = self._set_rover_mode(gcs, int(p[1]))
        elif cmd == mav.MAV_CMD_MISSION_START:
            result, why = self._mission_start(gcs, int(p[0]))
        elif cmd == mav.MAV_CMD_DO_SET_MISSION_CURRENT:
            result, why = self._set_current(gcs, int(p[0]))
            if result == mav.MAV_RESULT_ACCEPTED:
                out += self._mission_events()
        elif cmd == mav.MAV_CMD_REQUEST_MESSAGE:
            msgid = int(p[0])
            reply = self.build(msgid, t_s) if msgid in REQUESTABLE else None
            if msgid not in REQUESTABLE:
                result = mav.MAV_RESULT_UNSUPPORTED
            elif reply is None:
                result = mav.MAV_RESULT_FAILED  # nothing fresh to say (no fix yet)
            else:
                out.append(self._ack(gcs, cmd, mav.MAV_RESULT_ACCEPTED))
                out.append(Send(gcs[3], reply))
                return out
        elif cmd == mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            out.append(self._ack(gcs, cmd, mav.MAV_RESULT_ACCEPTED))
            out.append(Send(gcs[3], self.build(mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION, t_s)))
            return out
        elif cmd == mav.MAV_CMD_REQUEST_PROTOCOL_VERSION and self._protocol_version is not None:
            out.append(self._ack(gcs, cmd, mav.MAV_RESULT_ACCEPTED))
            out.append(Send(gcs[3], self._protocol_version()))
            return out
        elif cmd == mav.MAV_CMD_SET_MESSAGE_INTERVAL:
            result, why = self._set_interval(gcs[3], int(p[0]), p[1], tick)
        elif cmd == mav.MAV_CMD_DO_CHANGE_SPEED:
            why = "speed is set by the SPEED_SCALE parameter"
        if why:
            out += self._refuse_text(gcs, why)
        out.insert(0, self._ack(gcs, cmd, result))
        return out

    def _commanding(self, gcs: GcsKey) -> str:
        return "" if self.session.may_command(gcs) else "another ground station holds control"

    def _arm_disarm(self, gcs: GcsKey, arm: float, magic: float) -> tuple[int, str]:
        if arm < 0.5 and round(magic) == FORCE_DISARM:
            self._abort()  # Abort: accepted from any ground station
            return mav.MAV_RESULT_ACCEPTED, ""
        why = self._commanding(gcs)
        if why:
            return mav.MAV_RESULT_DENIED, why
        if arm >= 0.5:
            self.session.arm()
            pose = self._pose()
            if pose is not None:
                self._home = (pose[1].lat_deg, pose[1].lon_deg)  # ArduPilot: home at arming
        else:
            self.robot.abort()  # a stop and mode 2
            self.session.disarm()
            self._manual_selected = False
        self.session.commanded(gcs, True)
        return mav.MAV_RESULT_ACCEPTED, ""

    def _abort(self) -> None:
        self.robot.abort()
        self.session.disarm()
        self._manual_selected = False

    def _set_rover_mode(self, gcs: GcsKey, mode: int) -> tuple[int, str]:
        if mode not in SUPPORTED_MODES:
            return mav.MAV_RESULT_UNSUPPORTED, f"mode {mode} unsupported (0, 4, 10 only)"
        why = self._commanding(gcs)
        if why:
            return mav.MAV_RESULT_DENIED, why
        if mode == ROVER_AUTO:
            if not self.session.armed:
                return mav.MAV_RESULT_TEMPORARILY_REJECTED, "arm first: AUTO moves the robot"
            outcome = self.robot.set_mode(Mode.AUTO)
        else:
            outcome = self.robot.set_mode(Mode.MANUAL)
            if outcome.accepted:
                self._manual_selected = mode == ROVER_MANUAL
        return self._outcome(gcs, outcome)

    def _outcome(self, gcs: GcsKey, outcome: Outcome) -> tuple[int, str]:
        self.session.commanded(gcs, outcome.accepted)
        if outcome.accepted:
            return mav.MAV_RESULT_ACCEPTED, ""
        return mav.MAV_RESULT_DENIED, outcome.reason or f"refused (0x{int(outcome.code):02X})"

    def _mission_start(self, gcs: GcsKey, first: int) -> tuple[int, str]:
        why = self._commanding(gcs)
        if why:
            return mav.MAV_RESULT_DENIED, why
        if not self.session.armed:
            return mav.MAV_RESULT_TEMPORARILY_REJECTED, "arm first: MISSION_START moves the robot"
        if len(self.robot.waypoints()) < 2:
            return mav.MAV_RESULT_DENIED, "no route: upload at least two waypoints"
        if first > 0:
            self.robot.select_segment(max(first - 2, 0))
        return self._outcome(gcs, self.robot.set_mode(Mode.AUTO))

    def _set_current(self, gcs: GcsKey, seq: int) -> tuple[int, str]:
        n = len(self.robot.waypoints())
        if not 0 <= seq <= n:
            return mav.MAV_RESULT_DENIED, f"item {seq} does not exist (0..{n})"
        why = self._commanding(gcs)
        if why:
            return mav.MAV_RESULT_DENIED, why
        # Item s is driven to along segment s − 2 (item 1, the first waypoint, starts segment 0).
        self.robot.select_segment(max(seq - 2, 0))
        self._last_cursor = self.robot.cursor()
        return mav.MAV_RESULT_ACCEPTED, ""

    def _set_interval(
        self, link: Hashable, msgid: int, interval_us: float, tick: int
    ) -> tuple[int, str]:
        if msgid not in STREAMABLE:
            return mav.MAV_RESULT_UNSUPPORTED, f"message {msgid} cannot be streamed"
        key = _link_key(link)
        if interval_us < 0:
            self.session.cancel(key, msgid)
        elif interval_us == 0:
            hz = DEFAULT_RATES_HZ.get(msgid)
            if hz is None:
                self.session.cancel(key, msgid)
            else:
                self.session.subscribe(key, msgid, _period_ticks(1.0 / hz), tick)
        elif math.isfinite(interval_us):
            self.session.subscribe(key, msgid, _period_ticks(interval_us * 1e-6), tick)
        else:
            return mav.MAV_RESULT_DENIED, "interval not finite"
        return mav.MAV_RESULT_ACCEPTED, ""

    def _manual_control(
        self, gcs: GcsKey, msg: Any, tick: int, wall_s: float, t_s: float
    ) -> list[Send]:
        if (
            not self.session.armed
            or not self.session.may_command(gcs)
            or self.rover_mode() != ROVER_MANUAL
        ):
            self.manual_ignored += 1  # no ack exists for MANUAL_CONTROL: counted and dropped
            return []
        x = max(-1000, min(1000, int(msg.x))) / 1000.0
        r = max(-1000, min(1000, int(msg.r))) / 1000.0
        outcome = self.robot.drive(x * self.max_linear_mps, -r * self.max_angular_radps)
        self.session.commanded(gcs, outcome.accepted)
        if not outcome.accepted:
            self.manual_ignored += 1
        return []

    def _set_mode_msg(
        self, gcs: GcsKey, msg: Any, tick: int, wall_s: float, t_s: float
    ) -> list[Send]:
        # SET_MODE (deprecated) has no ack of its own: answer as DO_SET_MODE would.
        if not int(msg.base_mode) & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            result, why = mav.MAV_RESULT_UNSUPPORTED, "only custom (Rover) modes"
        else:
            result, why = self._set_rover_mode(gcs, int(msg.custom_mode))
        out = [self._ack(gcs, mav.MAV_CMD_DO_SET_MODE, result)]
        if why:
            out += self._refuse_text(gcs, why)
        return out

    # --- parameters -----------------------------------------------------------------------
    def _param_value(self, index: int) -> Any:
        p = self.params.at(index)
        assert p is not None
        return mav.MAVLink_param_value_message(
            p.param_id.encode("ascii"),
            float(p.get()),
            mav.MAV_PARAM_TYPE_REAL32,
            len(self.params),
            index,
        )

    def _param_list(
        self, gcs: GcsKey, msg: Any, tick: int, wall_s: float, t_s: float
    ) -> list[Send]:
        return [Send(gcs[3], self._param_value(i)) for i in range(len(self.params))]

    def _param_read(
        self, gcs: GcsKey, msg: Any, tick: int, wall_s: float, t_s: float
    ) -> list[Send]:
        index = int(msg.param_index)
        if index < 0:
            found = self.params.index(_text(msg.param_id))
            if found is None:
                return []  # the protocol's answer to an unknown id is silence
            index = found
        if self.params.at(index) is None:
            return []
        return [Send(gcs[3], self._param_value(index))]

    def _param_set(self, gcs: GcsKey, msg: Any, tick: int, wall_s: float, t_s: float) -> list[Send]:
        name = _text(msg.param_id)
        index = self.params.index(name)
        if index is None:
            return self._refuse_text(gcs, f"unknown parameter {name!r}")
        why = self._commanding(gcs)
        if not why:
            try:
                self.params.set(name, float(msg.param_value))
                self.session.commanded(gcs, True)
                log.info("parameter %s set to %g", name, float(msg.param_value))
            except ParamError as e:
                why = str(e)
        out = [Send(gcs[3], self._param_value(index))]  # the value now in force, either way
        if why:
            out += self._refuse_text(gcs, why)
        return out

    # --- missions -------------------------------------------------------------------------
    def _mission_ack(self, gcs: GcsKey, result: int, mission_type: int = 0) -> Send:
        return Send(gcs[3], mav.MAVLink_mission_ack_message(gcs[1], gcs[2], result, mission_type))

    def _request_list(
        self, gcs: GcsKey, msg: Any, tick: int, wall_s: float, t_s: float
    ) -> list[Send]:
        mission_type = int(getattr(msg, "mission_type", 0))
        count = len(self.mission_items()) if mission_type == mav.MAV_MISSION_TYPE_MISSION else 0
        # No fence or rally points: their lists are empty (not an error for the GCS).
        return [
            Send(gcs[3], mav.MAVLink_mission_count_message(gcs[1], gcs[2], count, mission_type))
        ]

    def _request_item(
        self, gcs: GcsKey, msg: Any, tick: int, wall_s: float, t_s: float
    ) -> list[Send]:
        mission_type = int(getattr(msg, "mission_type", 0))
        items = self.mission_items() if mission_type == mav.MAV_MISSION_TYPE_MISSION else []
        seq = int(msg.seq)
        if not 0 <= seq < len(items):
            return [self._mission_ack(gcs, mav.MAV_MISSION_INVALID_SEQUENCE, mission_type)]
        lat, lon = items[seq]
        current = 1 if seq == self.current_seq() else 0
        frame = mav.MAV_FRAME_GLOBAL if seq == 0 else mav.MAV_FRAME_GLOBAL_RELATIVE_ALT
        if msg.get_type() == "MISSION_REQUEST_INT":
            item: Any = mav.MAVLink_mission_item_int_message(
                gcs[1], gcs[2], seq, frame + (0 if seq == 0 else 3), mav.MAV_CMD_NAV_WAYPOINT,
                current, 1, 0.0, 0.0, 0.0, 0.0, _deg_e7(lat), _deg_e7(lon), 0.0, mission_type,
            )  # fmt: skip
        else:
            item = mav.MAVLink_mission_item_message(
                gcs[1], gcs[2], seq, frame, mav.MAV_CMD_NAV_WAYPOINT,
                current, 1, 0.0, 0.0, 0.0, 0.0, lat, lon, 0.0, mission_type,
            )  # fmt: skip
        return [Send(gcs[3], item)]

    def _count(self, gcs: GcsKey, msg: Any, tick: int, wall_s: float, t_s: float) -> list[Send]:
        mission_type = int(getattr(msg, "mission_type", 0))
        if mission_type != mav.MAV_MISSION_TYPE_MISSION:
            return [self._mission_ack(gcs, mav.MAV_MISSION_UNSUPPORTED, mission_type)]
        why = self._commanding(gcs)
        if why:
            return [
                self._mission_ack(gcs, mav.MAV_MISSION_DENIED),
                *self._refuse_text(gcs, why),
            ]
        count = int(msg.count)
        if count == 0:
            self.robot.clear_waypoints()
            self.session.commanded(gcs, True)
            return [self._mission_ack(gcs, mav.MAV_MISSION_ACCEPTED)]
        self._uploads[gcs] = _Upload(count, [], 0, True, wall_s)
        return [self._ask(gcs, 0)]

    def _ask(self, gcs: GcsKey, seq: int) -> Send:
        return Send(gcs[3], mav.MAVLink_mission_request_int_message(gcs[1], gcs[2], seq, 0))

    def _item(self, gcs: GcsKey, msg: Any, tick: int, wall_s: float, t_s: float) -> list[Send]:
        up = self._uploads.get(gcs)
        if up is None or int(getattr(msg, "mission_type", 0)) != mav.MAV_MISSION_TYPE_MISSION:
            return []  # not uploading: a stray or repeated item
        seq = int(msg.seq)
        if seq != up.next_seq:
            return [self._ask(gcs, up.next_seq)]  # a repeat or a gap: ask for the one we need
        is_int = msg.get_type() == "MISSION_ITEM_INT"
        scale = 1e-7 if is_int else 1.0
        lat, lon = float(msg.x) * scale, float(msg.y) * scale
        if seq > 0:  # item 0 is home: ArduPilot ignores it on upload, so does this robot
            refusal = self._refuse_item(int(msg.command), int(msg.frame), lat, lon)
            if refusal is not None:
                del self._uploads[gcs]
                code, why = refusal
                return [
                    self._mission_ack(gcs, code),
                    *self._refuse_text(gcs, f"mission item {seq}: {why}"),
                ]
            up.items.append((lat, lon))
        up.next_seq += 1
        up.asked_wall_s = wall_s
        up.retries = 0
        if up.next_seq < up.count:
            return [self._ask(gcs, up.next_seq)]
        del self._uploads[gcs]
        return self._replace_route(gcs, up.items)

    def _refuse_item(
        self, command: int, frame: int, lat: float, lon: float
    ) -> tuple[int, str] | None:
        if command == mav.MAV_CMD_DO_CHANGE_SPEED:
            return mav.MAV_MISSION_UNSUPPORTED, "DO_CHANGE_SPEED refused: speed is SPEED_SCALE"
        if command != mav.MAV_CMD_NAV_WAYPOINT:
            return mav.MAV_MISSION_UNSUPPORTED, f"command {command} unsupported (NAV_WAYPOINT)"
        if frame not in GLOBAL_FRAMES:
            return mav.MAV_MISSION_UNSUPPORTED_FRAME, f"frame {frame} is not a global frame"
        if not (math.isfinite(lat) and MIN_LAT_DEG <= lat <= MAX_LAT_DEG):
            return mav.MAV_MISSION_INVALID_PARAM5_X, f"latitude {lat!r} outside the UTM domain"
        if not (math.isfinite(lon) and MIN_LON_DEG <= lon <= MAX_LON_DEG):
            return mav.MAV_MISSION_INVALID_PARAM6_Y, f"longitude {lon!r} outside the UTM domain"
        return None

    def _replace_route(self, gcs: GcsKey, points: Sequence[tuple[float, float]]) -> list[Send]:
        """Upload replaces the route; a waypoint the robot refuses leaves the old route."""
        old = list(self.robot.waypoints())
        self.robot.clear_waypoints()
        for i, (lat, lon) in enumerate(points):
            outcome = self.robot.add_waypoint(lat, lon)
            if not outcome.accepted:
                self.robot.clear_waypoints()
                for p in old:
                    self.robot.add_waypoint(*p)
                code = _ADD_REFUSED_TO_MISSION.get(int(outcome.code), mav.MAV_MISSION_ERROR)
                return [
                    self._mission_ack(gcs, code),
                    *self._refuse_text(gcs, f"mission item {i + 1}: {outcome.reason}"),
                ]
        self.session.commanded(gcs, True)
        self._last_cursor = self.robot.cursor()
        return [self._mission_ack(gcs, mav.MAV_MISSION_ACCEPTED)]

    def _retry_uploads(self, wall_s: float) -> list[Send]:
        out: list[Send] = []
        for gcs, up in list(self._uploads.items()):
            if wall_s - up.asked_wall_s < UPLOAD_RETRY_S:
                continue
            if up.retries >= UPLOAD_RETRIES:
                del self._uploads[gcs]
                out.append(self._mission_ack(gcs, mav.MAV_MISSION_OPERATION_CANCELLED))
                continue
            up.retries += 1
            up.asked_wall_s = wall_s
            out.append(self._ask(gcs, up.next_seq))
        return out

    def _clear(self, gcs: GcsKey, msg: Any, tick: int, wall_s: float, t_s: float) -> list[Send]:
        mission_type = int(getattr(msg, "mission_type", 0))
        if mission_type in (mav.MAV_MISSION_TYPE_MISSION, mav.MAV_MISSION_TYPE_ALL):
            why = self._commanding(gcs)
            if why:
                return [
                    self._mission_ack(gcs, mav.MAV_MISSION_DENIED, mission_type),
                    *self._refuse_text(gcs, why),
                ]
            self.robot.clear_waypoints()
            self._uploads.pop(gcs, None)
            self._last_cursor = self.robot.cursor()
        return [self._mission_ack(gcs, mav.MAV_MISSION_ACCEPTED, mission_type)]

    def _set_current_msg(
        self, gcs: GcsKey, msg: Any, tick: int, wall_s: float, t_s: float
    ) -> list[Send]:
        result, why = self._set_current(gcs, int(msg.seq))
        if result != mav.MAV_RESULT_ACCEPTED:
            return self._refuse_text(gcs, why)
        self._last_current = None  # MISSION_CURRENT is the answer
        return self._mission_events()

    def _mission_ack_in(
        self, gcs: GcsKey, msg: Any, tick: int, wall_s: float, t_s: float
    ) -> list[Send]:
        return []  # the end of a download: nothing to keep

    def _rtcm_data(self, gcs: GcsKey, msg: Any, tick: int, wall_s: float, t_s: float) -> list[Send]:
        # Corrections move nothing: accepted from any ground station (not commanding).
        if self._on_rtcm is None:
            self.ignored_messages += 1
            return []
        r = self._rtcm.setdefault(gcs, RtcmReassembler())
        whole = r.feed(int(msg.flags), bytes(msg.data)[: max(0, int(msg.len))])
        if whole:
            self._on_rtcm(whole)
        return []

    def _command_any(
        self, gcs: GcsKey, msg: Any, tick: int, wall_s: float, t_s: float
    ) -> list[Send]:
        return self._command(gcs, msg, tick, wall_s, t_s)


#: How many leading parameters each handled command reads as numbers (NaN or ∞ there: DENIED).
_FINITE_PARAMS = {
    mav.MAV_CMD_COMPONENT_ARM_DISARM: 2,
    mav.MAV_CMD_DO_FLIGHTTERMINATION: 1,
    mav.MAV_CMD_DO_SET_MODE: 2,
    mav.MAV_CMD_MISSION_START: 1,
    mav.MAV_CMD_DO_SET_MISSION_CURRENT: 1,
    mav.MAV_CMD_REQUEST_MESSAGE: 1,
    mav.MAV_CMD_SET_MESSAGE_INTERVAL: 2,
}


def _period_ticks(period_s: float) -> int:
    return max(1, round(period_s / TICK_S))


def _is_gcs(key: Hashable) -> bool:
    return isinstance(key, tuple) and len(key) == 4 and key[0] == "gcs"


_Handler = Callable[[MavlinkVehicle, GcsKey, Any, int, float, float], list[Send]]
_HANDLERS: dict[str, _Handler] = {
    "COMMAND_LONG": MavlinkVehicle._command_any,
    "COMMAND_INT": MavlinkVehicle._command_any,
    "SET_MODE": MavlinkVehicle._set_mode_msg,
    "MANUAL_CONTROL": MavlinkVehicle._manual_control,
    "PARAM_REQUEST_LIST": MavlinkVehicle._param_list,
    "PARAM_REQUEST_READ": MavlinkVehicle._param_read,
    "PARAM_SET": MavlinkVehicle._param_set,
    "MISSION_REQUEST_LIST": MavlinkVehicle._request_list,
    "MISSION_REQUEST_INT": MavlinkVehicle._request_item,
    "MISSION_REQUEST": MavlinkVehicle._request_item,
    "MISSION_COUNT": MavlinkVehicle._count,
    "MISSION_ITEM_INT": MavlinkVehicle._item,
    "MISSION_ITEM": MavlinkVehicle._item,
    "MISSION_CLEAR_ALL": MavlinkVehicle._clear,
    "MISSION_SET_CURRENT": MavlinkVehicle._set_current_msg,
    "MISSION_ACK": MavlinkVehicle._mission_ack_in,
    "GPS_RTCM_DATA": MavlinkVehicle._rtcm_data,
}
