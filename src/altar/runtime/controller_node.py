"""Controller node (6.1): the onboard chain at 20 Hz in the contract's modes.

- auto (1): the chain drives the route (estimator → controller → limiters → failsafes);
- manual (2): the MCC's Set differential, through the same limiters, with a 0.5 s dead-man that
  counts WALL seconds (the MCC lives in wall time);
- calibration (3): manual driving while eq. 6.1 collects 60 successive GPS headings above 2 m/s;
  the offset is stored in the calibration file, the mode becomes 2 and Guidance bit0 is set.

The node reads the GPSPosition, Heading and ROC4Velocity topics and publishes ROC4SetVelocity and
SystemError; the server reads its Guidance, Pose and Aim samples.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass, replace
from datetime import UTC, datetime

from altar.control.chain import (
    MODE_AUTO,
    MODE_CALIBRATION,
    MODE_MANUAL,
    ChainOutput,
    OnboardChain,
)
from altar.control.failsafe import StopReason
from altar.control.health import ChainHealth
from altar.estimation.calibration import CalibrationMode, CompassCalibration, MirrorVerdict
from altar.estimation.measurements import (
    MODE_RTK_FIXED,
    HeadingMeasurement,
    OdometryMeasurement,
    PositionMeasurement,
)
from altar.geo import compass_deg_to_heading_rad, heading_rad_to_compass_deg
from altar.mission.session import DeadMan
from altar.protocol.codes import GuidanceFlag
from altar.runtime.planner_node import WaypointPlannerNode
from altar.runtime.topics import (
    ControlMode,
    GpsPosition,
    Heading,
    Roc4Battery,
    Roc4IoCard,
    Roc4Velocity,
    SystemError,
    Topics,
)
from altar.vehicle.params import ROBUROC4, VehicleParams

log = logging.getLogger(__name__)

REFUSED = 0x05


@dataclass(frozen=True, slots=True)
class ControllerConfig:
    control_period_s: float = 0.05
    deadman_s: float = 0.5
    #: Battery below this (%) → system error 0x01; with battery_low_hold also a stop.
    battery_low_pct: int = 20
    battery_low_hold: bool = False

    def __post_init__(self) -> None:
        if not 0 <= self.battery_low_pct <= 100:
            raise ValueError(f"battery_low_pct {self.battery_low_pct!r} is not in 0..100")
        if not (self.control_period_s > 0 and self.deadman_s > 0):
            raise ValueError("control_period_s and deadman_s must be > 0 s")


@dataclass(frozen=True, slots=True)
class GuidanceSample:
    t_s: float
    mode: int
    flags: int  # bits 0–3 of the Guidance status (bit4 is per client, set by the server)
    segment_index: int
    cross_track_m: float
    distance_to_target_m: float


@dataclass(frozen=True, slots=True)
class PoseSample:
    t_s: float
    lat_deg: float
    lon_deg: float
    heading_deg: float
    speed_mps: float
    position_mode: int
    satellites: int


@dataclass(frozen=True, slots=True)
class AimSample:
    t_s: float
    lat_deg: float
    lon_deg: float


FLAG_CALIBRATED = GuidanceFlag.HEADING_CALIBRATED
FLAG_RTK_FIXED = GuidanceFlag.RTK_FIXED
FLAG_ROUTE_ACTIVE = GuidanceFlag.ROUTE_ACTIVE
FLAG_SAFETY_STOP = GuidanceFlag.SAFETY_STOP
FLAG_GAMEPAD_OVERRIDE = GuidanceFlag.GAMEPAD_OVERRIDE


class ControllerNode:
    def __init__(
        self,
        topics: Topics,
        planner: WaypointPlannerNode,
        chain: OnboardChain,
        calibration: CompassCalibration | None,
        store_calibration: Callable[[CompassCalibration], None],
        clock: Callable[[], float],
        wall: Callable[[], float],
        config: ControllerConfig | None = None,
        vehicle: VehicleParams = ROBUROC4,
    ) -> None:
        self.topics = topics
        self.vehicle = vehicle
        self.planner = planner
        self.chain = chain
        self.calibration = calibration
        self._store_calibration = store_calibration
        self._clock = clock
        self._wall = wall
        self.config = config if config is not None else ControllerConfig()
        #: The manual dead-man (wall seconds), the mission session's rule.
        self.deadman = DeadMan(self.config.deadman_s)
        self._calibration_mode: CalibrationMode | None = None
        self._last_heading: Heading | None = None
        self._last_gps: GpsPosition | None = None
        self.last_output: ChainOutput | None = None
        #: The chain's latest self-assessment (status 0x15); defaults until the chain reports.
        self.health = ChainHealth()
        self.guidance: GuidanceSample | None = None
        self.pose: PoseSample | None = None
        self.aim: AimSample | None = None
        self.overruns = 0
        self.cycles = 0
        self.calibration_warning: str | None = None
        topics.gps_position.subscribe(self._on_gps)
        topics.heading.subscribe(self._on_heading)
        topics.velocity.subscribe(self._on_velocity)
        topics.battery.subscribe(self._on_battery)
        topics.iocard.subscribe(self._on_iocard)
        self._battery_low = False
        self._stop_after_route = False
        self._bumper = False
        self.gamepad_override = False
        planner.on_cleared = self._on_route_cleared

    # --- state --------------------------------------------------------------------------
    @property
    def mode(self) -> int:
        return self.chain.mode

    @property
    def calibrated(self) -> bool:
        return self.calibration is not None

    @property
    def rtk_fixed(self) -> bool:
        g = self._last_gps
        return g is not None and g.position_mode == MODE_RTK_FIXED

    # --- inputs -------------------------------------------------------------------------
    def _on_gps(self, msg: GpsPosition) -> None:
        self._last_gps = msg
        frame = self.planner.frame
        course = compass_deg_to_heading_rad(msg.course_deg)
        if frame is not None:
            x, y = frame.to_local(msg.lat_deg, msg.lon_deg)
            self.chain.on_position(
                # t_s is the fix's GPS time; the chain maps it to robot time from the arrival.
                PositionMeasurement(
                    msg.t_gps_s, x, y, msg.speed_mps, course, msg.position_mode, msg.satellites
                ),
                msg.t_rx_s,
            )
        if self.mode == MODE_CALIBRATION and self._calibration_mode is not None:
            h = self._last_heading
            if h is None:
                return
            status = self._calibration_mode.update(course, msg.speed_mps, h.heading_mag_rad)
            if status.mirror is MirrorVerdict.MIRRORED:
                self.calibration_warning = (
                    "compass turns against the GPS course: an axis is mirrored; "
                    "fix the wiring or the axis signs — no offset can correct it"
                )
                log.error("calibration: %s", self.calibration_warning)
            elif status.offset is not None:
                self._finish_calibration(status.offset.offset_deg)

    def _finish_calibration(self, offset_deg: float) -> None:
        base = self.calibration if self.calibration is not None else CompassCalibration()
        cal = replace(
            base,
            heading_offset_deg=offset_deg,
            source="calibration mode (eq. 6.1, 60 GPS headings above 2 m/s)",
            created=datetime.now(UTC),
        )
        self.calibration = cal
        self._store_calibration(cal)
        self._calibration_mode = None
        # The heading the estimator saw jumps by the new offset: start it afresh.
        self.chain.estimator.reset()
        log.info("calibration: heading offset %.2f° stored; mode 2", offset_deg)
        self.chain.set_mode(MODE_MANUAL)
        self.topics.control_mode.publish(ControlMode(MODE_MANUAL), self._clock())

    def _on_heading(self, msg: Heading) -> None:
        self._last_heading = msg
        # Eq. 6.2: the offset is added once it is known. Uncalibrated, the estimator still gets
        # the raw heading so the robot can report a pose and be driven by hand (auto is refused).
        offset = self.calibration.heading_offset_rad if self.calibration is not None else 0.0
        self.chain.on_heading(
            HeadingMeasurement(msg.t_rx_s, msg.heading_mag_rad + offset), msg.t_rx_s
        )

    def _on_velocity(self, msg: Roc4Velocity) -> None:
        c = self.vehicle.half_track_m
        d = msg.omega_radps * c
        self.chain.on_odometry(OdometryMeasurement(msg.t_s, msg.v_mps - d, msg.v_mps + d), msg.t_s)

    def _on_battery(self, msg: Roc4Battery) -> None:
        low = msg.remaining_pct < self.config.battery_low_pct
        if low and not self._battery_low:
            log.warning("battery low: %d %%", msg.remaining_pct)
            if self.config.battery_low_hold and self.chain.mode == MODE_AUTO:
                self._trip(StopReason.BATTERY_LOW, f"battery {msg.remaining_pct} %")
            else:
                self.raise_alert(StopReason.BATTERY_LOW)
        self._battery_low = low

    def _on_iocard(self, msg: Roc4IoCard) -> None:
        pressed = msg.front_bumper or msg.rear_bumper
        if pressed and not self._bumper:
            which = "front" if msg.front_bumper else "rear"
            log.error("%s bumper pressed: immediate stop", which)
            self._trip(StopReason.SAFETY_STOP, f"{which} bumper")
        self._bumper = pressed
        if msg.gamepad_a != self.gamepad_override:
            self.gamepad_override = msg.gamepad_a
            if msg.gamepad_a:
                log.warning("gamepad override: the base ignores the robot's commands")
            else:
                log.warning("gamepad released: the robot's commands act again")

    def link_lost(self, finish_route: bool) -> None:
        """The controlling MCC went silent: hold now, or finish the route in auto and then."""
        if finish_route and self.mode == MODE_AUTO and self.chain.route.active_segment():
            self._stop_after_route = True
            return
        self._trip(StopReason.SAFETY_STOP, "MCC link lost")

    def _trip(self, reason: StopReason, detail: str) -> None:
        """Stop at once (not at the next cycle) and report the cause, then 0x08."""
        for code in self.chain.trip(reason, detail):
            self.raise_alert(code)
        self.deadman.clear()
        self._calibration_mode = None
        self._command(0.0, 0.0)
        self.topics.control_mode.publish(ControlMode(MODE_MANUAL), self._clock())

    # --- commands (from the server) -----------------------------------------------------
    def set_mode(self, mode: int) -> tuple[int, str]:
        if mode == MODE_AUTO:
            if not self.calibrated:
                return REFUSED, "auto needs a heading calibration (run mode 3 first)"
            fs = self.chain.params.failsafe
            if fs.require_rtk_fixed and not self.rtk_fixed:
                return REFUSED, "auto needs RTK fixed (require_rtk_fixed is on)"
        self.chain.set_mode(mode)
        self.deadman.clear()
        self._stop_after_route = False
        if mode == MODE_CALIBRATION:
            self._calibration_mode = CalibrationMode()
            self.calibration_warning = None
        else:
            self._calibration_mode = None
        self.topics.control_mode.publish(ControlMode(mode), self._clock())
        return 0, ""

    def drive(self, v_mps: float, omega_radps: float) -> tuple[int, str]:
        if self.chain.safety_stop is not None:
            return REFUSED, (
                f"safety stop ({self.chain.safety_stop.name}) not cleared: send Set mode first"
            )
        if self.mode == MODE_AUTO:
            self.chain.set_mode(MODE_MANUAL)
            self.topics.control_mode.publish(ControlMode(MODE_MANUAL), self._clock())
        self.chain.set_manual(v_mps, omega_radps)
        self.deadman.feed(self._wall())
        return 0, ""

    def abort(self) -> None:
        self.chain.abort()
        self._calibration_mode = None
        self.deadman.clear()
        self._command(0.0, 0.0)
        self.topics.control_mode.publish(ControlMode(MODE_MANUAL), self._clock())

    def _on_route_cleared(self) -> None:
        if self.mode == MODE_AUTO:
            self.chain.abort()
            self._command(0.0, 0.0)
            self.topics.control_mode.publish(ControlMode(MODE_MANUAL), self._clock())

    def raise_alert(self, code: StopReason) -> None:
        self.topics.system_error.publish(SystemError(self._clock(), code), self._clock())

    # --- the control cycle --------------------------------------------------------------
    def step(self) -> ChainOutput:
        t = self._clock()
        self.cycles += 1
        if self.mode in (MODE_MANUAL, MODE_CALIBRATION) and self.deadman.expired(self._wall()):
            # The dead-man (wall seconds): no Set differential for 0.5 s stops the vehicle.
            self.chain.set_manual(0.0, 0.0)
        if self.mode == MODE_AUTO:
            # Conditions that persist: a bumper still pressed, a battery still low with hold.
            if self._bumper:
                self._trip(StopReason.SAFETY_STOP, "bumper pressed")
            elif self._battery_low and self.config.battery_low_hold:
                self._trip(StopReason.BATTERY_LOW, "battery low")
        cursor = self.chain.route.cursor
        out = self.chain.step(t)
        if self.chain.route.cursor != cursor:
            self.planner.publish_active()
        self._command(out.v_mps, out.omega_radps)
        for code in out.alerts:
            log.warning("failsafe: system error 0x%02x (%s)", code.value, code.name)
            self.raise_alert(code)
        if out.stop_reason is not None and out.alerts and self.chain.stop_detail:
            # The system error names the kind of stop; the log says what tripped it.
            log.warning("failsafe stop: %s", self.chain.stop_detail)
        if self._stop_after_route and (out.route_finished or self.mode != MODE_AUTO):
            self._stop_after_route = False
            self._trip(StopReason.SAFETY_STOP, "MCC link lost: route finished")
        if out.stop_reason is not None:
            self.topics.control_mode.publish(ControlMode(MODE_MANUAL), t)
        self.last_output = out
        self.health = out.health
        self._publish_samples(out, t)
        return out

    def _command(self, v: float, w: float) -> None:
        self.topics.set_velocity.publish(Roc4Velocity(self._clock(), v, w), self._clock())

    def _publish_samples(self, out: ChainOutput, t: float) -> None:
        flags = 0
        if self.calibrated:
            flags |= FLAG_CALIBRATED
        if self.rtk_fixed:
            flags |= FLAG_RTK_FIXED
        if out.route_active:
            flags |= FLAG_ROUTE_ACTIVE
        if self.chain.safety_stop is not None:
            flags |= FLAG_SAFETY_STOP
        if self.gamepad_override:
            flags |= FLAG_GAMEPAD_OVERRIDE
        d = out.diagnostics
        self.guidance = GuidanceSample(
            t, out.mode, flags, out.segment_index, d.cross_track_m, d.distance_to_target_m
        )
        frame = self.planner.frame
        est = out.estimate
        if frame is not None and est.has_position:
            lat, lon = frame.to_latlon(est.x_m, est.y_m)
            self.pose = PoseSample(
                t,
                lat,
                lon,
                heading_rad_to_compass_deg(est.heading_rad),
                est.v_mps,
                est.position_mode,
                est.satellites,
            )
            if out.route_active and d.aim_x_m is not None and d.aim_y_m is not None:
                alat, alon = frame.to_latlon(d.aim_x_m, d.aim_y_m)
                self.aim = AimSample(t, alat, alon)
            else:
                self.aim = None
        else:
            self.aim = None
