"""The robot as the MCC server sees it: `RobotInterface` over the planner and controller nodes.

This is the ServerNode's half that talks to the other nodes (table 6.1): commands become service
calls, statuses are the latest messages of the topics, each with a staleness limit.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

from altar.geo import heading_rad_to_compass_deg
from altar.protocol import (
    AimStatus,
    BatteryStatus,
    DiagnosticsStatus,
    DifferentialStatus,
    GpsStatus,
    GuidanceStatus,
    LocalisationStatus,
    MagnetometerStatus,
    Mode,
    PoseStatus,
    ResponseCode,
    SensorId,
    SystemErrorCode,
)
from altar.protocol.codes import NO_SEGMENT
from altar.runtime.controller_node import ControllerNode
from altar.runtime.diagnostics import diagnostics_status
from altar.runtime.planner_node import WaypointPlannerNode
from altar.runtime.topics import Roc4Position, SystemError, Topics
from altar.server import ACCEPTED, Outcome, Sample

#: Staleness limits (robot seconds): older samples are not sent (silence means stale).
STALE_S: dict[SensorId, float] = {
    SensorId.GPS: 1.0,
    SensorId.MAGNETOMETER: 0.5,
    SensorId.BATTERY: 10.0,
    SensorId.LOCALISATION: 1.0,
    SensorId.DIFFERENTIAL: 1.0,
    SensorId.GUIDANCE: 0.5,
    SensorId.POSE: 0.5,
    SensorId.AIM: 0.5,
}


class OnboardRobot:
    """Implements `altar.server.RobotInterface` for the onboard runtime."""

    def __init__(
        self,
        topics: Topics,
        planner: WaypointPlannerNode,
        controller: ControllerNode,
    ) -> None:
        self.topics = topics
        self.planner = planner
        self.controller = controller
        self._listener: Callable[[SystemErrorCode], None] | None = None
        self._anchor: tuple[float, float, float, float, float, float] | None = None
        topics.system_error.subscribe(self._forward_error)
        #: The RTCM forwarder (altar.rtk.forwarder.RtcmForwarder), set by the runtime: the
        #: correction age and "flowing" bit of Diagnostics.
        self.corrections: Any = None
        #: The flight recorder (altar.recorder.robot.RobotRecorder), set when it is attached:
        #: Diagnostics flags bit1 while its `recording` is true.
        self.recorder: Any = None

    # --- commands -----------------------------------------------------------------------
    def mode(self) -> Mode:
        return Mode(self.controller.mode)

    def set_mode(self, mode: Mode) -> Outcome:
        code, reason = self.controller.set_mode(int(mode))
        return ACCEPTED if code == 0 else Outcome(ResponseCode(code), reason)

    def abort(self) -> None:
        self.controller.abort()

    def drive(self, linear_mps: float, angular_radps: float) -> Outcome:
        code, reason = self.controller.drive(linear_mps, angular_radps)
        return ACCEPTED if code == 0 else Outcome(ResponseCode(code), reason)

    def add_waypoint(self, lat_deg: float, lon_deg: float) -> Outcome:
        code, reason = self.planner.add_waypoint(lat_deg, lon_deg)
        return ACCEPTED if code == 0 else Outcome(ResponseCode(code), reason)

    def clear_waypoints(self) -> None:
        self.planner.clear_waypoints()

    def waypoints(self) -> Sequence[tuple[float, float]]:
        return self.planner.get_waypoints()

    def heard_from_mcc(self) -> None:
        """Nothing to do: the link-loss watchdog reads the server's per-client timestamps
        (Runtime._watch_link), which also know which client holds control."""

    def set_error_listener(self, listener: Callable[[SystemErrorCode], None] | None) -> None:
        self._listener = listener

    def _forward_error(self, msg: SystemError) -> None:
        if self._listener is not None:
            self._listener(SystemErrorCode(int(msg.code)))

    # --- statuses -----------------------------------------------------------------------
    def diagnostics(self) -> DiagnosticsStatus:
        rec = self.recorder
        recording = rec is not None and bool(rec.recording)
        c = self.corrections
        if c is None:
            return diagnostics_status(self.controller.health, recording=recording)
        return diagnostics_status(
            self.controller.health,
            recording=recording,
            corrections_flowing=c.flowing(),
            correction_age_s=c.age_s(),
        )

    def latest(self, sensor: SensorId) -> Sample | None:
        stale = STALE_S.get(sensor, 1.0)
        t = self.topics
        c = self.controller
        if sensor == SensorId.GPS:
            g = t.gps_position.latest
            return None if g is None else Sample(g.t_rx_s, GpsStatus(g.lat_deg, g.lon_deg), stale)
        if sensor == SensorId.MAGNETOMETER:
            h = t.heading.latest
            if h is None or c.calibration is None:
                return None
            heading = heading_rad_to_compass_deg(
                h.heading_mag_rad + c.calibration.heading_offset_rad
            )
            return Sample(h.t_rx_s, MagnetometerStatus(heading), stale)
        if sensor == SensorId.BATTERY:
            b = t.battery.latest
            return (
                None if b is None else Sample(b.t_s, BatteryStatus(b.state, b.remaining_pct), stale)
            )
        if sensor == SensorId.DIFFERENTIAL:
            v = t.velocity.latest
            return (
                None
                if v is None
                else Sample(v.t_s, DifferentialStatus(v.v_mps, v.omega_radps), stale)
            )
        if sensor == SensorId.LOCALISATION:
            return self._localisation(stale)
        if sensor == SensorId.GUIDANCE:
            gd = c.guidance
            if gd is None:
                return None
            guidance = GuidanceStatus(
                gd.mode,
                gd.flags,
                gd.segment_index if gd.segment_index >= 0 else NO_SEGMENT,
                gd.cross_track_m,
                gd.distance_to_target_m,
            )
            return Sample(gd.t_s, guidance, stale)
        if sensor == SensorId.POSE:
            p = c.pose
            if p is None:
                return None
            pose = PoseStatus(
                p.lat_deg, p.lon_deg, p.heading_deg, p.speed_mps, p.position_mode, p.satellites
            )
            return Sample(p.t_s, pose, stale)
        if sensor == SensorId.AIM:
            a = c.aim
            return None if a is None else Sample(a.t_s, AimStatus(a.lat_deg, a.lon_deg), stale)
        return None

    def _localisation(self, stale: float) -> Sample | None:
        """The base's odometry placed on the map: its frame is anchored to the fused pose when
        base feedback first arrives together with an estimate."""
        pos: Roc4Position | None = self.topics.position.latest
        frame = self.planner.frame
        out = self.controller.last_output
        if pos is None or frame is None:
            return None
        if self._anchor is None:
            if out is None or not out.estimate.has_position:
                return None
            e = out.estimate
            self._anchor = (pos.x_m, pos.y_m, pos.heading_rad, e.x_m, e.y_m, e.heading_rad)
        bx, by, bh, ex, ey, eh = self._anchor
        rot = eh - bh
        dx, dy = pos.x_m - bx, pos.y_m - by
        x = ex + math.cos(rot) * dx - math.sin(rot) * dy
        y = ey + math.sin(rot) * dx + math.cos(rot) * dy
        lat, lon = frame.to_latlon(x, y)
        theta = heading_rad_to_compass_deg(pos.heading_rad + rot)
        return Sample(pos.t_s, LocalisationStatus(theta, lat, lon, pos.state), stale)
