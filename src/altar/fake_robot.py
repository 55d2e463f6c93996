"""An in-memory robot behind `RobotInterface`, so the MCC server runs on its own.

It keeps the contract's route semantics (0.1 m merge, mission origin, cursor, capacity, geofence),
modes with their refusals, the dead-man (wall seconds), a calibration run in mode 3, and a vehicle
that moves: the RobuROC4 dynamics of `altar.vehicle` driven by manual commands or, in auto, by a
small line-following law towards the next waypoint. It integrates lazily, up to the robot clock's
"now", whenever it is asked something — no task of its own.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from altar.control.health import ChainHealth
from altar.geo import LocalFrame, compass_deg_to_heading_rad, heading_rad_to_compass_deg, wrap_angle
from altar.planning.segments import inside_polygon
from altar.protocol import (
    AimStatus,
    BatteryStatus,
    DiagnosticsStatus,
    DifferentialStatus,
    GpsStatus,
    GuidanceFlag,
    GuidanceStatus,
    LocalisationStatus,
    MagnetometerStatus,
    Mode,
    PoseStatus,
    ResponseCode,
    SensorId,
    Status,
    SystemErrorCode,
)
from altar.protocol.codes import NO_SEGMENT
from altar.protocol.route import MERGE_DISTANCE_M
from altar.runtime.diagnostics import diagnostics_status
from altar.server import ACCEPTED, Outcome, Sample
from altar.vehicle import ROBUROC4, VehicleParams, VehicleState, step

_DT_S = 0.01


@dataclass(frozen=True, slots=True)
class FakeRobotParams:
    """Configuration of the in-memory robot (SI units, lat/lon in WGS-84 degrees)."""

    start_lat_deg: float = 57.0147
    start_lon_deg: float = 9.9860
    #: Initial heading, degrees clockwise from true north.
    start_heading_deg: float = 0.0
    #: Configured mission origin; None = the first waypoint added after start or after a clear.
    origin: tuple[float, float] | None = None
    max_distance_m: float = 2000.0
    #: Optional geofence polygon of (lat, lon) vertices; waypoints outside answer 0x03.
    geofence: tuple[tuple[float, float], ...] | None = None
    capacity: int = 65_535
    #: A valid heading calibration exists at start (as if loaded from the calibration file).
    calibrated: bool = True
    #: Auto refused unless the position mode is RTK fixed (the fake is always RTK fixed).
    require_rtk: bool = False
    auto_speed_mps: float = 1.0
    lookahead_m: float = 1.0
    arrive_m: float = 0.1
    dead_man_s: float = 0.5
    stale_after_s: float = 1.0
    #: Mode 3: a heading offset needs this many seconds above 2 m/s (60 GPS headings at 20 Hz).
    calibration_run_s: float = 3.0
    calibration_speed_mps: float = 2.0
    vehicle: VehicleParams = ROBUROC4

    def __post_init__(self) -> None:
        for name in ("max_distance_m", "auto_speed_mps", "lookahead_m", "dead_man_s"):
            v = getattr(self, name)
            if not (v > 0.0 and math.isfinite(v)):
                raise ValueError(f"FakeRobotParams.{name} must be positive, got {v!r}")
        if self.capacity < 0:
            raise ValueError(f"FakeRobotParams.capacity must be >= 0, got {self.capacity!r}")


class FakeRobot:
    """In-memory `RobotInterface`. `clock` is the robot clock (s), `wall` the wall clock (s)."""

    def __init__(
        self,
        params: FakeRobotParams | None = None,
        *,
        clock: Callable[[], float] = time.monotonic,
        wall: Callable[[], float] = time.monotonic,
    ) -> None:
        self.params = p = params or FakeRobotParams()
        self._clock = clock
        self._wall = wall
        self._world = LocalFrame.at(p.start_lat_deg, p.start_lon_deg)
        self._state = VehicleState(heading_rad=compass_deg_to_heading_rad(p.start_heading_deg))
        self._mode = Mode.MANUAL
        self._calibrated = p.calibrated
        self._safety_stop = False
        self._waypoints: list[tuple[float, float]] = []
        self._local: list[tuple[float, float]] = []  # waypoints in the world frame
        self._cursor = 0
        self._mission: LocalFrame | None = LocalFrame.at(*p.origin) if p.origin else None
        self._fence = (
            [self._world.to_local(lat, lon) for lat, lon in p.geofence] if p.geofence else None
        )
        self._command = (0.0, 0.0)
        self._last_drive_wall = -math.inf
        self._calib_s = 0.0
        self._aim: tuple[float, float] | None = None
        self._t = clock()
        self._wall_t = wall()
        self._listener: Callable[[SystemErrorCode], None] | None = None
        self._frozen: dict[SensorId, Sample] = {}
        self._cache_t = math.nan
        self._cache: dict[SensorId, Sample | None] = {}
        self.last_heard_wall = -math.inf

    # ---------------------------------------------------------------- RobotInterface
    def mode(self) -> Mode:
        self._advance()
        return self._mode

    def set_mode(self, mode: Mode) -> Outcome:
        self._advance()
        if mode == Mode.AUTO:
            if not self._calibrated:
                return Outcome(ResponseCode.REFUSED, "no valid heading calibration (run mode 3)")
            if self.params.require_rtk and not self._rtk_fixed():
                return Outcome(ResponseCode.REFUSED, "position mode is not RTK fixed")
        self._safety_stop = False
        self._mode = mode
        self._command = (0.0, 0.0)
        if mode == Mode.CALIBRATE:
            self._calib_s = 0.0
        return ACCEPTED

    def abort(self) -> None:
        self._advance()
        self._command = (0.0, 0.0)
        self._last_drive_wall = -math.inf
        self._mode = Mode.MANUAL

    def drive(self, linear_mps: float, angular_radps: float) -> Outcome:
        self._advance()
        if self._safety_stop:
            return Outcome(ResponseCode.REFUSED, "safety stop: clear it with Set mode")
        if self._mode == Mode.AUTO:
            self._mode = Mode.MANUAL
        self._command = self._limit(linear_mps, angular_radps)
        self._last_drive_wall = self._wall()
        return ACCEPTED

    def add_waypoint(self, lat_deg: float, lon_deg: float) -> Outcome:
        self._advance()
        mission = self._mission or LocalFrame.at(lat_deg, lon_deg)
        x, y = mission.to_local(lat_deg, lon_deg)
        if math.hypot(x, y) > self.params.max_distance_m:
            return Outcome(
                ResponseCode.OUT_OF_RANGE,
                f"{math.hypot(x, y):.0f} m from the mission origin, above "
                f"{self.params.max_distance_m:.0f} m",
            )
        wx, wy = self._world.to_local(lat_deg, lon_deg)
        if self._fence is not None and not inside_polygon(self._fence, wx, wy):
            return Outcome(ResponseCode.OUT_OF_RANGE, "outside the geofence")
        if self._local:
            px, py = self._local[-1]
            if math.hypot(wx - px, wy - py) < MERGE_DISTANCE_M:
                return ACCEPTED  # merged into the previous waypoint
        if len(self._waypoints) >= self.params.capacity:
            return Outcome(ResponseCode.LIST_FULL, f"the list holds {self.params.capacity}")
        self._mission = mission
        self._waypoints.append((lat_deg, lon_deg))
        self._local.append((wx, wy))
        return ACCEPTED

    def clear_waypoints(self) -> None:
        self._advance()
        self._waypoints.clear()
        self._local.clear()
        self._cursor = 0
        if self.params.origin is None:
            self._mission = None
        if self._mode == Mode.AUTO:
            self._mode = Mode.MANUAL
            self._command = (0.0, 0.0)

    def waypoints(self) -> Sequence[tuple[float, float]]:
        return tuple(self._waypoints)

    def latest(self, sensor: SensorId) -> Sample | None:
        self._advance()
        if sensor in self._frozen:
            return self._frozen[sensor]
        if self._cache_t != self._t:
            self._cache_t = self._t
            self._cache = {}
        if sensor not in self._cache:
            status = self._status(sensor)
            self._cache[sensor] = (
                None if status is None else Sample(self._t, status, self.params.stale_after_s)
            )
        return self._cache[sensor]

    def diagnostics(self) -> DiagnosticsStatus:
        # No estimator here: nothing is learnt or settled, so NaN and the defaults.
        return diagnostics_status(ChainHealth())

    def heard_from_mcc(self) -> None:
        self.last_heard_wall = self._wall()

    def set_error_listener(self, listener: Callable[[SystemErrorCode], None] | None) -> None:
        self._listener = listener

    # ---------------------------------------------------------------- test and demo hooks
    def emit_error(self, code: SystemErrorCode) -> None:
        """Report a system error to the server (broadcast to every client)."""
        if self._listener is not None:
            self._listener(code)

    def trigger_safety_stop(self, reason: SystemErrorCode) -> None:
        """Halt the vehicle, send the reason then 0x08; motion is refused until Set mode."""
        self._advance()
        self._safety_stop = True
        self._command = (0.0, 0.0)
        self.emit_error(reason)
        self.emit_error(SystemErrorCode.SAFETY_STOP)

    def freeze(self, sensor: SensorId) -> None:
        """Keep returning this sensor's current sample (it goes stale, as a silent sensor does)."""
        sample = self.latest(sensor)
        if sample is not None:
            self._frozen[sensor] = sample

    @property
    def state(self) -> VehicleState:
        self._advance()
        return self._state

    @property
    def cursor(self) -> int:
        return self._cursor

    @property
    def calibrated(self) -> bool:
        return self._calibrated

    # ---------------------------------------------------------------- simulation
    def _limit(self, v: float, w: float) -> tuple[float, float]:
        # The wheel pairs never turn opposite (r.3): |ω|·c ≤ |v|, and each pair within its limit.
        c = self.params.vehicle.half_track_m
        w = max(-abs(v) / c, min(abs(v) / c, w))
        vmax = self.params.vehicle.max_wheel_speed_mps
        peak = abs(v) + abs(w) * c
        if peak > vmax:
            v, w = v * vmax / peak, w * vmax / peak
        return v, w

    def _rtk_fixed(self) -> bool:
        return True

    def _route_active(self) -> bool:
        return self._mode == Mode.AUTO and self._cursor + 1 < len(self._local)

    def _advance(self) -> None:
        now, wall = self._clock(), self._wall()
        dt_total = now - self._t
        if dt_total <= 0.0:
            return
        # Share of the interval driven before the dead-man (wall seconds) fired.
        share = 1.0
        if self._mode != Mode.AUTO and self._command != (0.0, 0.0):
            expiry = self._last_drive_wall + self.params.dead_man_s
            if expiry <= self._wall_t:
                share = 0.0
            elif expiry < wall:
                share = (expiry - self._wall_t) / (wall - self._wall_t)
        t_cut = self._t + dt_total * share
        t = self._t
        while t < now:
            dt = min(_DT_S, now - t)
            if self._mode == Mode.AUTO:
                command = self._auto_command()
            else:
                if t >= t_cut:
                    self._command = (0.0, 0.0)
                command = self._command
            if command == (0.0, 0.0) and self._state.v_left_mps == self._state.v_right_mps == 0:
                break  # standing still: nothing to integrate
            self._state = step(self._state, command, dt, self.params.vehicle)
            self._calibration_step(dt)
            t += dt
        if share < 1.0:
            self._command = (0.0, 0.0)
        self._t, self._wall_t = now, wall

    def _calibration_step(self, dt: float) -> None:
        if self._mode != Mode.CALIBRATE:
            return
        v, _ = self._state.speeds(self.params.vehicle.half_track_m)
        self._calib_s = self._calib_s + dt if v > self.params.calibration_speed_mps else 0.0
        if self._calib_s >= self.params.calibration_run_s:
            self._calibrated = True
            self._mode = Mode.MANUAL

    def _segment_geometry(self) -> tuple[float, float, float, float, float]:
        """(along-track s, cross-track e (left +), length, unit dx, dy) on the cursor's segment."""
        (x0, y0), (x1, y1) = self._local[self._cursor], self._local[self._cursor + 1]
        dx, dy = x1 - x0, y1 - y0
        length = math.hypot(dx, dy)
        ux, uy = (dx / length, dy / length) if length > 0 else (1.0, 0.0)
        px, py = self._state.x_m - x0, self._state.y_m - y0
        return px * ux + py * uy, ux * py - uy * px, length, ux, uy

    def _auto_command(self) -> tuple[float, float]:
        while self._route_active():
            s, _, length, ux, uy = self._segment_geometry()
            if length - s > self.params.arrive_m:
                break
            self._cursor += 1
        if not self._route_active():
            self._aim = None
            return (0.0, 0.0)
        s, _, length, ux, uy = self._segment_geometry()
        x0, y0 = self._local[self._cursor]
        a = min(length, max(0.0, s) + self.params.lookahead_m)
        ax, ay = x0 + ux * a, y0 + uy * a
        self._aim = (ax, ay)
        err = wrap_angle(
            math.atan2(ay - self._state.y_m, ax - self._state.x_m) - self._state.heading_rad
        )
        tx, ty = self._local[self._cursor + 1]
        remaining = math.hypot(tx - self._state.x_m, ty - self._state.y_m)
        v = self.params.auto_speed_mps * max(0.3, math.cos(err))
        last = self._cursor + 2 == len(self._local)
        if last:  # slow down so the stop lands on the last waypoint
            v = min(v, max(0.1, 1.5 * remaining))
        return self._limit(v, 2.5 * err)

    def _status(self, sensor: SensorId) -> Status | None:
        st = self._state
        lat, lon = self._world.to_latlon(st.x_m, st.y_m)
        heading_deg = heading_rad_to_compass_deg(st.heading_rad)
        v, w = st.speeds(self.params.vehicle.half_track_m)
        if sensor == SensorId.GPS:
            return GpsStatus(lat, lon)
        if sensor == SensorId.MAGNETOMETER:
            return MagnetometerStatus(heading_deg)
        if sensor == SensorId.BATTERY:
            percent = max(0, 95 - int(self._t // 600.0))
            return BatteryStatus(2 if percent > 10 else 3, percent)
        if sensor == SensorId.LOCALISATION:
            return LocalisationStatus(heading_deg, lat, lon, 0)
        if sensor == SensorId.DIFFERENTIAL:
            return DifferentialStatus(v, w)
        if sensor == SensorId.POSE:
            return PoseStatus(lat, lon, heading_deg, abs(v), 3, 12)
        if sensor == SensorId.GUIDANCE:
            return self._guidance()
        if sensor == SensorId.AIM:
            if not self._route_active() or self._aim is None:
                return None
            return AimStatus(*self._world.to_latlon(*self._aim))
        return None

    def _guidance(self) -> GuidanceStatus:
        flags = GuidanceFlag.RTK_FIXED if self._rtk_fixed() else 0
        if self._calibrated:
            flags |= GuidanceFlag.HEADING_CALIBRATED
        if self._safety_stop:
            flags |= GuidanceFlag.SAFETY_STOP
        if not self._route_active():
            return GuidanceStatus(int(self._mode), flags, NO_SEGMENT, 0.0, 0.0)
        flags |= GuidanceFlag.ROUTE_ACTIVE
        _, e, _, _, _ = self._segment_geometry()
        tx, ty = self._local[self._cursor + 1]
        dist = math.hypot(tx - self._state.x_m, ty - self._state.y_m)
        return GuidanceStatus(int(self._mode), flags, self._cursor, e, dist)
