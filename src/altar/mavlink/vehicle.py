"""The MAVLink vehicle, sans-IO: decoded messages and times in, messages to send out.

The robot presents itself as an ArduPilot-compatible rover (MAV_AUTOPILOT_ARDUPILOTMEGA,
MAV_TYPE_GROUND_ROVER, Rover's modes MANUAL 0 / HOLD 4 / AUTO 10, mission item 0 = home). Every
rule shared with the ALTAR protocol — who holds control, link loss, arming — is asked of the
`MissionSession`; every state change goes through the same robot interface the MCC server uses.

A ground station is (sysid, compid, link); its link is lost when no HEARTBEAT comes from it for
the session's link timeout. Streams are per link, on the robot clock's ticks (as the MCC server's
statuses). Nothing here reads a clock or a socket: `receive` and `tick` are given the tick, the
wall time and the robot time, and return `Send`s for the shell to encode.

Here: links and ground stations, streams, commands, modes and arming, parameters, STATUSTEXT,
GPS_RTCM_DATA. The messages' contents are built in `telemetry.py`, the mission protocol is
`missions.py`.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Hashable
from typing import Any

from pymavlink.dialects.v20 import common as mav

from altar.mavlink.base import GcsKey, MavRobot, Send
from altar.mavlink.missions import MissionTransfer
from altar.mavlink.params import ParamError, ParamTable
from altar.mavlink.rover import (
    FORCE_DISARM,
    PROTOCOL_VERSION_ID,
    ROVER_AUTO,
    ROVER_HOLD,
    ROVER_MANUAL,
    SUPPORTED_MODES,
)
from altar.mavlink.telemetry import Telemetry, latest_pose
from altar.mission.session import MissionSession
from altar.protocol import (
    Mode,
    PoseStatus,
)
from altar.protocol.codes import TICK_S
from altar.rtk.fragments import RtcmReassembler
from altar.server import Outcome, Sample

log = logging.getLogger(__name__)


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


def _link_key(link: Hashable) -> tuple[str, Hashable]:
    return ("link", link)


def _text(value: Any) -> str:
    if isinstance(value, bytes):
        return value.split(b"\0", 1)[0].decode("ascii", "replace")
    return str(value).split("\0", 1)[0]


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
        self.telemetry = Telemetry(
            robot,
            sysid=sysid,
            rover_mode=self.rover_mode,
            armed=lambda: self.session.armed,
            home=self._home_or_origin,
            current_seq=self.current_seq,
            protocol_version=on_protocol_version,
        )
        self._rtcm: dict[GcsKey, RtcmReassembler] = {}
        self._links: list[Hashable] = []
        self.missions = MissionTransfer(
            robot,
            session,
            text=self._refuse_text,
            commanding=self._commanding,
            items=self.mission_items,
            current_seq=self.current_seq,
            route_changed=self._route_changed,
        )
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
        self.missions.forget(gcs)
        self._rtcm.pop(gcs, None)

    # --- the rover's view of the robot ----------------------------------------------------
    def rover_mode(self) -> int:
        mode = self.robot.mode()
        if mode == Mode.AUTO:
            return ROVER_AUTO
        if mode == Mode.MANUAL and not self._manual_selected:
            return ROVER_HOLD
        return ROVER_MANUAL  # manual driving, or ALTAR's calibration mode (driven by hand)

    def _pose(self) -> tuple[Sample, PoseStatus] | None:
        return latest_pose(self.robot)

    def build(self, msgid: int, t_s: float) -> Any | None:
        """The message `msgid` now, None if there is nothing fresh to say."""
        return self.telemetry.build(msgid, t_s)

    def health(self, t_s: float) -> int:
        return self.telemetry.health(t_s)

    def _mission_current(self) -> Any:
        return self.telemetry.mission_current()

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
        out += self.missions._retry_uploads(wall_s)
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
        if int(msg.target) not in (0, self.sysid):
            return []  # another vehicle's sticks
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
    def _set_current_msg(
        self, gcs: GcsKey, msg: Any, tick: int, wall_s: float, t_s: float
    ) -> list[Send]:
        result, why = self._set_current(gcs, int(msg.seq))
        if result != mav.MAV_RESULT_ACCEPTED:
            return self._refuse_text(gcs, why)
        self._last_current = None  # MISSION_CURRENT is the answer
        return self._mission_events()

    def _route_changed(self) -> None:
        self._last_cursor = self.robot.cursor()  # a new route: no items "reached" by it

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


def _missions(name: str) -> _Handler:
    """A mission message's handler: the vehicle's MissionTransfer method of that name."""

    def handle(
        v: MavlinkVehicle, gcs: GcsKey, msg: Any, tick: int, w: float, t: float
    ) -> list[Send]:
        out: list[Send] = getattr(v.missions, name)(gcs, msg, tick, w, t)
        return out

    return handle


_HANDLERS: dict[str, _Handler] = {
    "COMMAND_LONG": MavlinkVehicle._command_any,
    "COMMAND_INT": MavlinkVehicle._command_any,
    "SET_MODE": MavlinkVehicle._set_mode_msg,
    "MANUAL_CONTROL": MavlinkVehicle._manual_control,
    "PARAM_REQUEST_LIST": MavlinkVehicle._param_list,
    "PARAM_REQUEST_READ": MavlinkVehicle._param_read,
    "PARAM_SET": MavlinkVehicle._param_set,
    "MISSION_REQUEST_LIST": _missions("_request_list"),
    "MISSION_REQUEST_INT": _missions("_request_item"),
    "MISSION_REQUEST": _missions("_request_item"),
    "MISSION_COUNT": _missions("_count"),
    "MISSION_ITEM_INT": _missions("_item"),
    "MISSION_ITEM": _missions("_item"),
    "MISSION_CLEAR_ALL": _missions("_clear"),
    "MISSION_SET_CURRENT": MavlinkVehicle._set_current_msg,
    "MISSION_ACK": MavlinkVehicle._mission_ack_in,
    "GPS_RTCM_DATA": MavlinkVehicle._rtcm_data,
}
