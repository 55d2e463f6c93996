"""The MAVLink mission protocol, sans-IO: upload (replaces the route), download (home, then the
robot's route after its merge), clear; ArduPilot's convention, item 0 is home.

Every refusal is explicit: an item that is not NAV_WAYPOINT in a global frame ends the upload
with MAV_MISSION_UNSUPPORTED (or UNSUPPORTED_FRAME) and a STATUSTEXT; the robot's own checks end
it with INVALID_PARAM5_X / NO_SPACE and leave the previous route. A missing item is asked for
again every UPLOAD_RETRY_S wall seconds, UPLOAD_RETRIES times, then the upload is cancelled.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from pymavlink.dialects.v20 import common as mav

from altar.mavlink.base import GcsKey, MavRobot, Send
from altar.mission.session import MissionSession
from altar.protocol.codes import MAX_LAT_DEG, MAX_LON_DEG, MIN_LAT_DEG, MIN_LON_DEG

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


@dataclass(slots=True)
class _Upload:
    count: int
    items: list[tuple[float, float]]
    next_seq: int
    int_items: bool
    asked_wall_s: float
    retries: int = 0


def _deg_e7(value_deg: float) -> int:
    return round(value_deg * 1e7)


class MissionTransfer:
    """Uploads in progress (one per ground station) and the handlers of the mission messages."""

    def __init__(
        self,
        robot: MavRobot,
        session: MissionSession,
        *,
        text: Callable[[GcsKey, str], list[Send]],
        commanding: Callable[[GcsKey], str],
        items: Callable[[], list[tuple[float, float]]],
        current_seq: Callable[[], int],
        route_changed: Callable[[], None],
    ) -> None:
        self.robot = robot
        self.session = session
        self._text = text
        self._commanding = commanding
        self._items = items
        self._current_seq = current_seq
        self._route_changed = route_changed
        self.uploads: dict[GcsKey, _Upload] = {}

    def forget(self, gcs: GcsKey) -> None:
        self.uploads.pop(gcs, None)

    def _mission_ack(self, gcs: GcsKey, result: int, mission_type: int = 0) -> Send:
        return Send(gcs[3], mav.MAVLink_mission_ack_message(gcs[1], gcs[2], result, mission_type))

    def _request_list(
        self, gcs: GcsKey, msg: Any, tick: int, wall_s: float, t_s: float
    ) -> list[Send]:
        mission_type = int(getattr(msg, "mission_type", 0))
        count = len(self._items()) if mission_type == mav.MAV_MISSION_TYPE_MISSION else 0
        # No fence or rally points: their lists are empty (not an error for the GCS).
        return [
            Send(gcs[3], mav.MAVLink_mission_count_message(gcs[1], gcs[2], count, mission_type))
        ]

    def _request_item(
        self, gcs: GcsKey, msg: Any, tick: int, wall_s: float, t_s: float
    ) -> list[Send]:
        mission_type = int(getattr(msg, "mission_type", 0))
        items = self._items() if mission_type == mav.MAV_MISSION_TYPE_MISSION else []
        seq = int(msg.seq)
        if not 0 <= seq < len(items):
            return [self._mission_ack(gcs, mav.MAV_MISSION_INVALID_SEQUENCE, mission_type)]
        lat, lon = items[seq]
        current = 1 if seq == self._current_seq() else 0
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
                *self._text(gcs, why),
            ]
        count = int(msg.count)
        if count == 0:
            self.robot.clear_waypoints()
            self.session.commanded(gcs, True)
            return [self._mission_ack(gcs, mav.MAV_MISSION_ACCEPTED)]
        self.uploads[gcs] = _Upload(count, [], 0, True, wall_s)
        return [self._ask(gcs, 0)]

    def _ask(self, gcs: GcsKey, seq: int) -> Send:
        return Send(gcs[3], mav.MAVLink_mission_request_int_message(gcs[1], gcs[2], seq, 0))

    def _item(self, gcs: GcsKey, msg: Any, tick: int, wall_s: float, t_s: float) -> list[Send]:
        up = self.uploads.get(gcs)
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
                del self.uploads[gcs]
                code, why = refusal
                return [
                    self._mission_ack(gcs, code),
                    *self._text(gcs, f"mission item {seq}: {why}"),
                ]
            up.items.append((lat, lon))
        up.next_seq += 1
        up.asked_wall_s = wall_s
        up.retries = 0
        if up.next_seq < up.count:
            return [self._ask(gcs, up.next_seq)]
        del self.uploads[gcs]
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
                    *self._text(gcs, f"mission item {i + 1}: {outcome.reason}"),
                ]
        self.session.commanded(gcs, True)
        self._route_changed()
        return [self._mission_ack(gcs, mav.MAV_MISSION_ACCEPTED)]

    def _retry_uploads(self, wall_s: float) -> list[Send]:
        out: list[Send] = []
        for gcs, up in list(self.uploads.items()):
            if wall_s - up.asked_wall_s < UPLOAD_RETRY_S:
                continue
            if up.retries >= UPLOAD_RETRIES:
                del self.uploads[gcs]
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
                    *self._text(gcs, why),
                ]
            self.robot.clear_waypoints()
            self.uploads.pop(gcs, None)
            self._route_changed()
        return [self._mission_ack(gcs, mav.MAV_MISSION_ACCEPTED, mission_type)]
