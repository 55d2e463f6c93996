"""The one onboard chain: estimator → controller → limiters → failsafes, at the control rate.

`altar sim` and the robot's Controller node both run this class; only how measurements reach it
differs. It owns no clock: every call is given the robot's time.

A fix's time is the GPS's (the sentence's UTC); the chain places it on the robot's clock with its
ClockTracker (the lower envelope of arrival minus GPS time, less the latency the estimator
learnt) before the estimator sees it. Fixes arriving while the clock is seen to step are dropped.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

from altar.control.failsafe import FailsafeParams, StopReason, check_estimate
from altar.control.health import ChainHealth, Suspect
from altar.control.limits import LimiterParams, limit_command
from altar.estimation.clock import ClockTracker
from altar.estimation.estimator import Estimator
from altar.estimation.measurements import (
    MODE_RTK_FIXED,
    Estimate,
    HeadingMeasurement,
    OdometryMeasurement,
    PositionMeasurement,
)
from altar.guidance.base import NO_DIAGNOSTICS, Controller, Diagnostics, RouteView
from altar.planning.route import Route
from altar.planning.segments import inside_fence

MODE_AUTO = 1
MODE_MANUAL = 2
MODE_CALIBRATION = 3


@dataclass(frozen=True, slots=True)
class ChainParams:
    limiter: LimiterParams = field(default_factory=LimiterParams)
    failsafe: FailsafeParams = field(default_factory=FailsafeParams)
    #: Auto-mode cap, fraction of the controller's maximum speeds (0, 1].
    speed_scale: float = 1.0
    control_period_s: float = 0.05

    def __post_init__(self) -> None:
        if not 0.0 < self.speed_scale <= 1.0:
            raise ValueError(f"ChainParams.speed_scale {self.speed_scale!r} is not in (0, 1]")
        if not self.control_period_s > 0.0:
            raise ValueError(f"ChainParams.control_period_s {self.control_period_s!r} must be > 0")


@dataclass(frozen=True, slots=True)
class ChainOutput:
    """One control cycle's result: the limited command and what produced it."""

    t_s: float
    v_mps: float
    omega_radps: float
    mode: int
    estimate: Estimate
    diagnostics: Diagnostics
    #: Index of the active segment, −1 when none.
    segment_index: int
    route_active: bool
    #: Set on the cycle the last waypoint was reached.
    route_finished: bool = False
    #: Set on the cycle a failsafe stopped the vehicle.
    stop_reason: StopReason | None = None
    #: System errors raised this cycle, in order (a stop's cause, then 0x08).
    alerts: tuple[StopReason, ...] = ()
    #: The chain's self-assessment (status 0x15 Diagnostics), every cycle.
    health: ChainHealth = field(default_factory=ChainHealth)


class OnboardChain:
    """Runs the controller in auto and the failsafe policy; never resumes by itself after a stop.

    Manual speeds (modes 2 and 3) pass through the same limiters. The chain raises system errors
    as `ChainOutput.alerts`, in order (a stop's cause, then 0x08). A configuration suspect
    (0x0A) is raised once, when the estimator first names one; it is an alert, never a stop.
    """

    def __init__(
        self,
        controller: Controller,
        estimator: Estimator,
        route: Route,
        params: ChainParams | None = None,
    ) -> None:
        self.controller = controller
        self.estimator = estimator
        self.route = route
        self.params = params if params is not None else ChainParams()
        self.mode = MODE_MANUAL
        self.safety_stop: StopReason | None = None
        self.speed_scale = self.params.speed_scale
        self._auto_since_s: float | None = None
        self._rtk_degraded = False
        self._manual: tuple[float, float] = (0.0, 0.0)
        self._odometry_at_s: float | None = None
        self._vehicle_lost = False
        self._last_v = 0.0
        self._ground_speed = (0.0, -math.inf)  # GPS speed over ground (m/s), arrival time
        self._wheel_speed = 0.0
        self._stuck_since_s: float | None = None
        self._inside_fence = True
        self._acquired_segment = -1
        self.clock = ClockTracker()
        self._fix_latency_s = math.nan  # latency of the last fix placed (fixed part + jitter)
        self._suspect_raised = False
        #: What tripped the last safety stop, for logs and the operator.
        self.stop_detail = ""

    # Measurements go to the estimator; a fix once placed on the robot's clock.
    def on_position(self, m: PositionMeasurement, t_arrival_s: float) -> None:
        """m.t_s is the fix's GPS time; t_arrival_s the robot's clock at its arrival."""
        self._ground_speed = (m.speed_mps, t_arrival_s)
        if not self.clock.observe(m.t_s, t_arrival_s):
            return  # the robot's clock is stepping: this fix's time is unknown
        latency = self.estimator.estimate(t_arrival_s).gps_latency_s
        known = math.isfinite(latency)
        t_robot = self.clock.to_robot(m.t_s, t_arrival_s, latency if known else 0.0)
        self._fix_latency_s = t_arrival_s - t_robot if known else math.nan
        self.estimator.on_position(replace(m, t_s=t_robot), t_arrival_s)

    def on_heading(self, m: HeadingMeasurement, t_arrival_s: float) -> None:
        self.estimator.on_heading(m, t_arrival_s)

    def on_odometry(self, m: OdometryMeasurement, t_arrival_s: float) -> None:
        self._odometry_at_s = t_arrival_s
        self._wheel_speed = (m.v_left_mps + m.v_right_mps) / 2.0
        self.estimator.on_odometry(m, t_arrival_s)

    def set_mode(self, mode: int) -> None:
        """Change mode; entering auto clears a safety stop and resumes at the cursor."""
        if mode not in (MODE_AUTO, MODE_MANUAL, MODE_CALIBRATION):
            raise ValueError(f"mode {mode!r} is not 1 (auto), 2 (manual) or 3 (calibration)")
        if mode == MODE_AUTO and self.mode != MODE_AUTO:
            self.controller.reset()
            self._auto_since_s = None
            self._rtk_degraded = False
        self.safety_stop = None
        self.stop_detail = ""
        self._manual = (0.0, 0.0)
        self._stuck_since_s = None
        self.mode = mode

    def set_manual(self, v_mps: float, omega_radps: float) -> None:
        """The MCC's speeds for modes 2 and 3 (the caller runs the dead-man and zeroes them)."""
        self._manual = (v_mps, omega_radps)

    def abort(self) -> None:
        """Zero speed at once, mode 2; the route and its cursor are kept."""
        self.mode = MODE_MANUAL
        self._manual = (0.0, 0.0)

    def trip(self, reason: StopReason, detail: str) -> tuple[StopReason, ...]:
        """An external failsafe (bumper, battery, link loss): stop now, mode 2, no resuming.

        Returns the system errors to send: the cause (none for a bare safety stop), then 0x08.
        """
        self.safety_stop = reason
        self.stop_detail = detail
        self.mode = MODE_MANUAL
        self._manual = (0.0, 0.0)
        return (reason, StopReason.SAFETY_STOP) if reason != StopReason.SAFETY_STOP else (reason,)

    @property
    def effective_speed_scale(self) -> float:
        if self._rtk_degraded:
            return min(self.speed_scale, self.params.failsafe.slow_speed_scale)
        return self.speed_scale

    def step(self, t_s: float) -> ChainOutput:
        out = self._step(t_s)
        if out.stop_reason is not None:
            self._last_v = 0.0
        else:
            reason, detail = self._field_check(t_s, out)
            if reason is not None:
                out = self._stop(t_s, out.estimate, reason, list(out.alerts), detail)
            else:
                self._last_v = out.v_mps
        if out.health.suspect is not Suspect.NONE and not self._suspect_raised:
            self._suspect_raised = True
            out = replace(out, alerts=(*out.alerts, StopReason.CONFIG_SUSPECT))
        return out

    def health(self, est: Estimate) -> ChainHealth:
        """Diagnostics from an estimate and the clock tracker.

        gps_latency_s is the last placed fix's own latency (the estimator's fixed latency plus
        that fix's jitter above the envelope); NaN with an estimator that learns no latency,
        whose clock offset is then the envelope itself (offset + the receiver's latency).
        """
        latency = est.gps_latency_s
        offset = self.clock.offset_s(latency if math.isfinite(latency) else 0.0)
        suspect = Suspect(est.config_suspect)  # the monitor's codes are the enum's
        return ChainHealth(
            gps_latency_s=self._fix_latency_s,
            clock_offset_s=offset,
            antenna_x_m=est.antenna_m[0],
            antenna_y_m=est.antenna_m[1],
            yaw_rate_scale=est.yaw_rate_scale,
            speed_scale=est.speed_scale,
            clock_settled=self.clock.settled,
            lever_arm_learnt=est.lever_arm_learnt,
            suspect=suspect,
        )

    def _field_check(self, t_s: float, out: ChainOutput) -> tuple[StopReason | None, str]:
        """Stuck, geofence and cross-track abort: judged on the estimate, in every mode."""
        fs = self.params.failsafe
        est = out.estimate
        # Measured speed: the GPS's over the ground while it is fresh (spinning wheels in mud
        # still count as stuck), else the wheels'.
        speed, at = self._ground_speed
        measured = speed if t_s - at <= 1.0 else abs(self._wheel_speed)
        if abs(self._last_v) >= fs.stuck_command_mps and measured < fs.stuck_speed_mps:
            if self._stuck_since_s is None:
                self._stuck_since_s = t_s
            elif t_s - self._stuck_since_s >= fs.stuck_time_s:
                return StopReason.STUCK, "commanded motion but not moving"
        else:
            self._stuck_since_s = None
        if fs.geofence_local and est.has_position:
            inside = inside_fence(fs.geofence_local, fs.geofence_holes_local, est.x_m, est.y_m)
            in_hole = inside_fence(fs.geofence_local, (), est.x_m, est.y_m) and not inside
            left = self._inside_fence and not inside
            self._inside_fence = inside
            # Leaving stops in any mode; outside, auto is stopped again at once, while manual
            # driving stays possible so the operator can bring the vehicle back in.
            moving = out.v_mps != 0.0 or abs(est.v_mps) > 0.01
            if (left and moving) or (not inside and out.mode == MODE_AUTO and moving):
                return StopReason.SAFETY_STOP, (
                    "entered a keep-out area of the geofence" if in_hole else "left the geofence"
                )
        if out.mode == MODE_AUTO and out.segment_index >= 0:
            xte = abs(out.diagnostics.cross_track_m)
            seg = self.route.segment(out.segment_index)
            # Acquired as simulation.md scores it: on the line, heading along it, moving.
            if (
                self._acquired_segment != out.segment_index
                and seg is not None
                and xte <= 0.055
                and math.cos(est.heading_rad - seg.direction_rad) > 0.0
                and est.v_mps > 0.05
            ):
                self._acquired_segment = out.segment_index
            if (
                fs.max_xte_abort_m is not None
                and self._acquired_segment == out.segment_index
                and xte > fs.max_xte_abort_m
            ):
                return StopReason.SAFETY_STOP, f"cross-track error {xte:.2f} m after acquisition"
        return None, ""

    def _step(self, t_s: float) -> ChainOutput:
        est = self.estimator.estimate(t_s)
        fs = self.params.failsafe
        alerts: list[StopReason] = []
        # Vehicle feedback counts as lost only once it has been heard (a robot starts silent).
        feedback_age = 0.0 if self._odometry_at_s is None else t_s - self._odometry_at_s
        if feedback_age >= fs.vehicle_feedback_timeout_s - 1e-9:
            if not self._vehicle_lost:
                self._vehicle_lost = True
                alerts.append(StopReason.VEHICLE_LINK_LOST)
                if self.mode == MODE_AUTO:
                    return self._stop(t_s, est, StopReason.VEHICLE_LINK_LOST, [])
            return self._output(t_s, 0.0, 0.0, est, NO_DIAGNOSTICS, alerts=alerts)
        self._vehicle_lost = False
        if self.mode != MODE_AUTO:
            v, w = limit_command(*self._manual, self.params.limiter)
            return self._output(t_s, v, w, est, NO_DIAGNOSTICS)
        seg = self.route.active_segment()
        if seg is None:
            return self._output(t_s, 0.0, 0.0, est, NO_DIAGNOSTICS)
        if self._auto_since_s is None:
            self._auto_since_s = t_s
        # Ages count from entering auto at the latest: a robot switched to auto before its first
        # fix waits (zero command) for up to the same limits, then stops.
        in_auto_s = t_s - self._auto_since_s
        reason = check_estimate(
            min(est.position_age_s, in_auto_s), min(est.compass_or_heading_age_s, in_auto_s), fs
        )
        if reason is not None:
            return self._stop(t_s, est, reason, alerts)
        if est.position_age_s == math.inf or est.heading_age_s == math.inf:
            return self._output(t_s, 0.0, 0.0, est, NO_DIAGNOSTICS, alerts=alerts)
        if fs.require_rtk_fixed and est.position_mode != MODE_RTK_FIXED:
            if fs.rtk_loss == "stop":
                return self._stop(t_s, est, StopReason.RTK_LOST, alerts)
            if not self._rtk_degraded:
                self._rtk_degraded = True
                alerts.append(StopReason.RTK_LOST)
        elif self._rtk_degraded:
            self._rtk_degraded = False
        view = RouteView(seg, self.route.next_segment(), self.effective_speed_scale)
        cmd = self.controller.step(t_s, est, view)
        if cmd.advance:
            seg = self.route.advance()
            view = RouteView(seg, self.route.next_segment(), self.effective_speed_scale)
            cmd = self.controller.step(t_s, est, view)
        if cmd.finished:
            # The cursor rests on the last waypoint: added waypoints extend the route from it.
            self.route.advance()
            return self._output(t_s, 0.0, 0.0, est, cmd.diagnostics, finished=True, alerts=alerts)
        v, w = limit_command(cmd.v_mps, cmd.omega_radps, self.params.limiter)
        return self._output(t_s, v, w, est, cmd.diagnostics, alerts=alerts)

    def _stop(
        self,
        t_s: float,
        est: Estimate,
        reason: StopReason,
        alerts: list[StopReason],
        detail: str = "",
    ) -> ChainOutput:
        raised = self.trip(reason, detail or reason.name.lower().replace("_", " "))
        return self._output(
            t_s, 0.0, 0.0, est, NO_DIAGNOSTICS, stop_reason=reason, alerts=[*alerts, *raised]
        )

    def _output(
        self,
        t_s: float,
        v: float,
        w: float,
        est: Estimate,
        diag: Diagnostics,
        *,
        finished: bool = False,
        stop_reason: StopReason | None = None,
        alerts: list[StopReason] | None = None,
    ) -> ChainOutput:
        seg = self.route.active_segment()
        active = seg is not None and self.mode == MODE_AUTO
        return ChainOutput(
            t_s,
            v,
            w,
            self.mode,
            est,
            diag,
            seg.index if seg is not None else -1,
            active,
            finished,
            stop_reason,
            tuple(alerts or ()),
            self.health(est),
        )
