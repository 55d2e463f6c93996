"""What the dashboard knows about the robot, in the map's local metres, as JSON-ready dicts.

Plain state, no I/O: statuses and routes go in with the wall time they arrived (`t_unix_s`), the
page's messages come out. The map frame is fixed once and kept for the dashboard's lifetime, so the
trail and the route stay put across reconnects: the configured origin, else the first waypoint of
the robot's route at the first connection, else the first pose (or GPS fix) received.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from altar.geo import GeoError, LocalFrame, compass_deg_to_heading_rad
from altar.protocol import (
    AimStatus,
    BatteryStatus,
    DiagnosticsFlag,
    DiagnosticsStatus,
    DifferentialStatus,
    GpsStatus,
    GuidanceFlag,
    GuidanceStatus,
    Mode,
    PoseStatus,
    Status,
)
from altar.protocol.codes import NO_FIX, NO_SEGMENT, suspect_meaning
from altar.vehicle import ROBUROC4

POSITION_MODE_NAMES = {0: "autonomous", 1: "differential", 2: "RTK float", 3: "RTK fixed"}
BATTERY_STATE_NAMES = {0: "charging", 1: "charged", 2: "ok", 3: "critical"}
MODE_LABELS = {int(Mode.AUTO): "auto", int(Mode.MANUAL): "manual", int(Mode.CALIBRATE): "calibrate"}


@dataclass(frozen=True, slots=True)
class TelemetryParams:
    """Trail and plot bookkeeping (metres, wall seconds)."""

    #: A pose is added to the trail once it is this far from the last trail point.
    trail_step_m: float = 0.10
    trail_max_points: int = 20_000
    #: Cross-track history kept for the plot, and its sampling step (a robot run faster than the
    #: wall sends more statuses per second than a plot needs).
    xte_window_s: float = 60.0
    xte_step_s: float = 0.1
    #: The aim point is shown only while it keeps arriving (the robot sends it only in auto).
    aim_timeout_s: float = 0.5
    #: Standstill for "route complete": measured speeds below these.
    standstill_mps: float = 0.02
    standstill_radps: float = 0.02

    def __post_init__(self) -> None:
        for name in ("trail_step_m", "xte_window_s", "xte_step_s", "aim_timeout_s"):
            v = getattr(self, name)
            if not (v > 0.0 and math.isfinite(v)):
                raise ValueError(f"TelemetryParams.{name} must be positive, got {v!r}")
        if self.trail_max_points < 2:
            raise ValueError(
                f"TelemetryParams.trail_max_points must be >= 2, got {self.trail_max_points!r}"
            )


def _r(v: float, nd: int = 3) -> float | None:
    return round(v, nd) if math.isfinite(v) else None


def diagnostics_fields(d: DiagnosticsStatus) -> dict[str, Any]:
    """Status 0x15 for the Diagnostics panel: NaN (not known yet) as null, flags as booleans."""
    return {
        "gps_latency_s": _r(d.gps_latency_s, 4),
        "clock_offset_s": _r(d.clock_offset_s, 3),
        "correction_age_s": _r(d.correction_age_s, 1),
        "antenna_x_m": _r(d.antenna_x_m, 3),
        "antenna_y_m": _r(d.antenna_y_m, 3),
        "yaw_rate_scale": _r(d.yaw_rate_scale, 4),
        "speed_scale": _r(d.speed_scale, 4),
        "clock_settled": bool(d.flags & DiagnosticsFlag.CLOCK_SETTLED),
        "lever_arm_learnt": bool(d.flags & DiagnosticsFlag.LEVER_ARM_LEARNT),
        "recording": bool(d.flags & DiagnosticsFlag.RECORDING),
        "corrections_flowing": bool(d.flags & DiagnosticsFlag.CORRECTIONS_FLOWING),
        "configuration_suspect": bool(d.flags & DiagnosticsFlag.CONFIGURATION_SUSPECT),
        "suspect": d.suspect,
        "suspect_name": suspect_meaning(d.suspect),
    }


class MapFrame:
    """The map frame, which the telemetries of a fleet share: fixed once, by whichever robot
    reports first (or the configured origin), so every robot is drawn on one map."""

    def __init__(self, origin: tuple[float, float] | None = None) -> None:
        self.frame: LocalFrame | None = LocalFrame.at(*origin) if origin else None


class Telemetry:
    """The latest statuses, the route, the trail and the cross-track history."""

    def __init__(
        self,
        origin: tuple[float, float] | None = None,
        params: TelemetryParams | None = None,
        map_frame: MapFrame | None = None,
    ) -> None:
        self.params = params or TelemetryParams()
        self.map = map_frame if map_frame is not None else MapFrame(origin)
        self.version = 0  # bumped on every change the page should see
        self.route_version = 0
        self.route: tuple[tuple[float, float], ...] = ()
        self.pose: PoseStatus | None = None
        self.pose_t = -math.inf
        self.guidance: GuidanceStatus | None = None
        self.battery: BatteryStatus | None = None
        self.differential: DifferentialStatus | None = None
        self.gps: GpsStatus | None = None
        self.aim: AimStatus | None = None
        self.aim_t = -math.inf
        self.diagnostics: DiagnosticsStatus | None = None
        self.trail: deque[tuple[float, float]] = deque(maxlen=self.params.trail_max_points)
        self.xte: deque[tuple[float, float | None]] = deque()
        self._next_xte_t = -math.inf
        #: The route was seen active in auto since it was last set: its end is "complete".
        self._route_was_active = False
        #: Called with (x, y, segment or None while not driving a route in auto) per pose.
        self.on_pose: Callable[[float, float, int | None], None] | None = None

    @property
    def frame(self) -> LocalFrame | None:
        return self.map.frame

    @frame.setter
    def frame(self, frame: LocalFrame | None) -> None:
        self.map.frame = frame

    # ---------------------------------------------------------------- input
    def ensure_frame(self, lat_deg: float, lon_deg: float) -> bool:
        """Fix the map frame at this point if none is set yet; True if it was set now."""
        if self.frame is not None:
            return False
        self.frame = LocalFrame.at(lat_deg, lon_deg)
        self.version += 1
        return True

    def set_route(self, points: Sequence[tuple[float, float]]) -> bool:
        """The robot's waypoint list (lat, lon degrees); True if it changed."""
        route = tuple((float(a), float(b)) for a, b in points)
        if route and self.frame is None:
            self.ensure_frame(*route[0])
        if route == self.route:
            return False
        self._route_was_active = False
        self.route = route
        self.route_version += 1
        self.version += 1
        return True

    def apply(self, status: Status, t_unix_s: float) -> None:
        """Take one status received at wall time `t_unix_s`."""
        if isinstance(status, PoseStatus):
            self.ensure_frame(status.lat_deg, status.lon_deg)
            self.pose, self.pose_t = status, t_unix_s
            self._extend_trail(status)
            if self.on_pose is not None:
                xy = self.local(status.lat_deg, status.lon_deg)
                if xy is not None:
                    self.on_pose(xy[0], xy[1], self.driving_segment())
        elif isinstance(status, GuidanceStatus):
            self.guidance = status
            if status.mode == Mode.AUTO and status.flags & GuidanceFlag.ROUTE_ACTIVE:
                self._route_was_active = True
            self._sample_xte(status, t_unix_s)
        elif isinstance(status, BatteryStatus):
            self.battery = status
        elif isinstance(status, DifferentialStatus):
            self.differential = status
        elif isinstance(status, GpsStatus):
            self.ensure_frame(status.lat_deg, status.lon_deg)
            self.gps = status
        elif isinstance(status, AimStatus):
            self.aim, self.aim_t = status, t_unix_s
        elif isinstance(status, DiagnosticsStatus):
            self.diagnostics = status
        else:
            return
        self.version += 1

    def _extend_trail(self, pose: PoseStatus) -> None:
        xy = self.local(pose.lat_deg, pose.lon_deg)
        if xy is None:
            return
        if self.trail:
            lx, ly = self.trail[-1]
            if math.hypot(xy[0] - lx, xy[1] - ly) < self.params.trail_step_m:
                return
        self.trail.append((round(xy[0], 3), round(xy[1], 3)))

    def _sample_xte(self, g: GuidanceStatus, t: float) -> None:
        # On a grid of xte_step_s, so statuses arriving on their own period cannot beat with it.
        step = self.params.xte_step_s
        if t < self._next_xte_t:
            return
        self._next_xte_t = self._next_xte_t + step if t < self._next_xte_t + step else t + step
        active = bool(g.flags & GuidanceFlag.ROUTE_ACTIVE) and g.segment_index != NO_SEGMENT
        self.xte.append((round(t, 3), _r(g.cross_track_m) if active else None))
        while self.xte and self.xte[0][0] < t - self.params.xte_window_s:
            self.xte.popleft()

    def driving_segment(self) -> int | None:
        """The segment the robot drives in auto, or None (not in auto, no route active)."""
        g = self.guidance
        if g is None or g.mode != Mode.AUTO or not g.flags & GuidanceFlag.ROUTE_ACTIVE:
            return None
        return None if g.segment_index == NO_SEGMENT else g.segment_index

    @property
    def route_complete(self) -> bool:
        """The contract's end of a route: bit2 cleared in mode 1 (after it was set for this
        route), no safety stop, and the vehicle standing."""
        g = self.guidance
        if g is None or g.mode != Mode.AUTO or len(self.route) < 2:
            return False
        if g.flags & (GuidanceFlag.ROUTE_ACTIVE | GuidanceFlag.SAFETY_STOP):
            return False
        d = self.differential
        standing = d is None or (
            abs(d.linear_mps) < self.params.standstill_mps
            and abs(d.angular_radps) < self.params.standstill_radps
        )
        return self._route_was_active and standing

    # ---------------------------------------------------------------- geometry
    def local(self, lat_deg: float, lon_deg: float) -> tuple[float, float] | None:
        if self.frame is None:
            return None
        try:
            return self.frame.to_local(lat_deg, lon_deg)
        except GeoError:
            return None

    def latlon(self, x_m: float, y_m: float) -> tuple[float, float]:
        """Map metres → (lat, lon); ValueError when no frame is fixed yet."""
        if self.frame is None:
            raise ValueError("the map has no frame yet (no pose, route or --origin received)")
        return self.frame.to_latlon(x_m, y_m)

    # ---------------------------------------------------------------- output
    def frame_message(self) -> dict[str, Any]:
        f = self.frame
        return {
            "type": "frame",
            "origin": None if f is None else {"lat": f.origin_lat_deg, "lon": f.origin_lon_deg},
            "vehicle": {"length_m": ROBUROC4.length_m, "width_m": ROBUROC4.width_m},
        }

    def route_message(self) -> dict[str, Any]:
        points = []
        for lat, lon in self.route:
            xy = self.local(lat, lon)
            points.append(
                {
                    "lat": lat,
                    "lon": lon,
                    "x": None if xy is None else round(xy[0], 3),
                    "y": None if xy is None else round(xy[1], 3),
                }
            )
        return {"type": "route", "points": points}

    def history_message(self) -> dict[str, Any]:
        return {"type": "history", "trail": list(self.trail), "xte": list(self.xte)}

    def live_message(self, now_unix_s: float) -> dict[str, Any]:
        """The current values for the panels and markers."""
        msg: dict[str, Any] = {"type": "telemetry", "t": round(now_unix_s, 3)}
        p = self.pose
        if p is not None:
            xy = self.local(p.lat_deg, p.lon_deg)
            msg["pose"] = {
                "lat": p.lat_deg,
                "lon": p.lon_deg,
                "x": None if xy is None else round(xy[0], 3),
                "y": None if xy is None else round(xy[1], 3),
                "heading_deg": _r(p.heading_deg, 2),
                "heading_rad": _r(compass_deg_to_heading_rad(p.heading_deg), 4),
                "speed_mps": _r(p.speed_mps),
                "position_mode": p.position_mode,
                "position_mode_name": "no fix"
                if p.position_mode == NO_FIX
                else POSITION_MODE_NAMES.get(p.position_mode, f"mode {p.position_mode}"),
                "satellites": p.satellites,
                "age_s": round(now_unix_s - self.pose_t, 2),
            }
        g = self.guidance
        if g is not None:
            active = bool(g.flags & GuidanceFlag.ROUTE_ACTIVE) and g.segment_index != NO_SEGMENT
            msg["guidance"] = {
                "mode": g.mode,
                "mode_name": MODE_LABELS.get(g.mode, f"mode {g.mode}"),
                "calibrated": bool(g.flags & GuidanceFlag.HEADING_CALIBRATED),
                "rtk_fixed": bool(g.flags & GuidanceFlag.RTK_FIXED),
                "route_active": active,
                "safety_stop": bool(g.flags & GuidanceFlag.SAFETY_STOP),
                "holds_control": bool(g.flags & GuidanceFlag.HOLDS_CONTROL),
                "segment": g.segment_index if active else None,
                "xte_m": _r(g.cross_track_m) if active else None,
                "distance_m": _r(g.distance_to_target_m, 2) if active else None,
                "route_complete": self.route_complete,
            }
        if self.battery is not None:
            b = self.battery
            msg["battery"] = {
                "state": b.state,
                "state_name": BATTERY_STATE_NAMES.get(b.state, f"state {b.state}"),
                "percent": b.remaining_percent,
            }
        if self.differential is not None:
            d = self.differential
            msg["differential"] = {"v_mps": _r(d.linear_mps), "w_radps": _r(d.angular_radps)}
        if self.gps is not None:
            xy = self.local(self.gps.lat_deg, self.gps.lon_deg)
            if xy is not None:
                msg["gps"] = {"x": round(xy[0], 3), "y": round(xy[1], 3)}
        if self.diagnostics is not None:
            msg["diagnostics"] = diagnostics_fields(self.diagnostics)
        aim_fresh = now_unix_s - self.aim_t <= self.params.aim_timeout_s
        in_auto = g is not None and g.mode == Mode.AUTO
        if self.aim is not None and aim_fresh and in_auto:
            xy = self.local(self.aim.lat_deg, self.aim.lon_deg)
            if xy is not None:
                msg["aim"] = {"x": round(xy[0], 3), "y": round(xy[1], 3)}
        # The newest few samples: the page appends those newer than what it has, so a late or
        # skipped message leaves no gap in the plot.
        n = len(self.xte)
        msg["xte_tail"] = [list(self.xte[i]) for i in range(max(0, n - 10), n)]
        return msg
