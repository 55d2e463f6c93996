"""Pose fusion: an extended Kalman filter over GPS, compass and odometry.

State (centre of the vehicle, not the antenna): x, y (m), heading θ (rad CCW from east), compass
bias b (rad, what the compass adds to θ), yaw-rate scale s (true yaw rate ÷ odometry yaw rate,
1 − skid), speed scale k (true speed ÷ odometry speed), the antenna lever arm ax, ay (m, vehicle
frame), the GPS's fixed latency L (s) and a world-frame drift dx, dy (m/s: a side slope's creep,
which the wheels do not see; without it a creeping vehicle at a stop drags k towards 0). The drift
is corrected only while the wheels are nearly still (moving, it cannot be told from a heading or
speed-scale error).

- Odometry drives the prediction (dead reckoning), so a GPS outage is bridged, and a skid-steer's
  overstated yaw rate is learnt as s. Skid changes with the ground: the heading's process noise
  grows with the yaw rate, and a GPS fix that the model cannot explain while turning (into or out
  of mud) re-opens s so it re-learns within a few fixes.
- A GPS fix measures the ANTENNA: centre + R(θ)·lever arm. Its velocity (speed, course) measures
  R(θ)·(k·v − s·ω·a_y, s·ω·a_x), which makes the heading observable to a fraction of a degree
  whenever the vehicle moves.
- The lever arm starts at the configured (tape-measured) antenna position with a prior of a few
  centimetres and is learnt in turns: the antenna's rotation about the centre and the ω × a term
  of its velocity show it; going straight it cannot be told from the centre's own position, so it
  stays where it was, and a surprising fix (a sudden skid) does not move it either. It counts as
  learnt once both axes are known to `lever_arm_learnt_sigma_m` (5 mm, 1-sigma).
- The compass measures θ + b; an innovation outside the gate (a degauss spike, an outlier) is
  rejected, so b converges to the compass's residual bias while moving.
- Fixes carry the time they were taken: a late fix is compared with the stored state of its own
  time and the correction applied now (a stored-state update), so GPS latency costs no lag.
- That time is placed on the robot's clock by the chain's ClockTracker, which sees only offset +
  latency; it subtracts the latency this filter reports (`Estimate.gps_latency_s`) when it places
  a fix. The filter learns L against the odometry: a fix taken L earlier than assumed lags by
  the antenna's velocity × the error (H = −v_antenna), which shows whenever the speed changes
  (at a constant speed it is a constant along-track offset, like the lever arm's x).
- The robot's clock may step (an NTP correction): odometry time running backwards, or jumping
  ahead by more than `clock_step_s`, re-bases the filter's times instead of dead-reckoning the jump.

The filter knows only the configuration (antenna position, half track) and its own tuning below;
never a scenario's noise, bias, latency or slip.
"""

from __future__ import annotations

import math
from bisect import bisect_left
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from altar.estimation.measurements import (
    MODE_NO_FIX,
    MODE_RTK_FIXED,
    MODE_RTK_FLOAT,
    Estimate,
    HeadingMeasurement,
    OdometryMeasurement,
    PositionMeasurement,
)
from altar.estimation.monitor import ConfigMonitor, Learnt
from altar.geo import wrap_angle
from altar.vehicle.params import ROBUROC4

Vector = NDArray[np.float64]
Matrix = NDArray[np.float64]

IX, IY, ITH, IB, IS, IK, IAX, IAY, IL, IDX, IDY = range(11)
N_STATE = 11


@dataclass(frozen=True, slots=True)
class FusionParams:
    """Configuration (antenna, half track) and filter tuning (SI units, 1-sigma figures)."""

    #: Configured antenna position in the vehicle frame (x forward, y left) (m).
    antenna_m: tuple[float, float] = (0.0, 0.0)
    half_track_m: float = ROBUROC4.half_track_m
    #: Position noise assumed for an RTK fixed fix, per axis (m); float fixes ×10, others ×100.
    gps_sigma_m: float = 0.015
    #: Velocity noise assumed for a fixed fix, per axis (m/s).
    gps_velocity_sigma_mps: float = 0.02
    compass_sigma_rad: float = math.radians(1.0)
    #: Compass innovation gate (in sigmas of the predicted innovation).
    compass_gate: float = 3.0
    #: GPS position / velocity gates (sigmas).
    gps_gate: float = 5.0
    #: After this many consecutive rejections a sensor is accepted again (re-synchronising).
    max_consecutive_rejects: int = 12
    #: Prior spreads.
    initial_bias_sigma_rad: float = math.radians(4.0)
    initial_yaw_scale_sigma: float = 0.2
    initial_speed_scale_sigma: float = 0.05
    #: The configured antenna position is a tape measurement: this good per axis (m).
    antenna_sigma_m: float = 0.02
    #: The lever arm is corrected only while turning faster than this (rad/s), and only from
    #: fixes the model explains (normalised innovation squared per component below this): a
    #: heading gone wrong in a sudden skid must not be learnt as a lever arm.
    lever_arm_min_yaw_rate_radps: float = 0.3
    lever_arm_max_nis: float = 3.0
    #: Ground changes (into or out of mud) step the skid: a GPS update this surprising (NIS per
    #: component) while turning re-opens the yaw-rate scale to this spread, so it re-learns in
    #: a few fixes instead of the random walk's tens of seconds.
    skid_change_nis: float = 4.0
    skid_change_sigma: float = 0.15
    #: ... and so do this many compass refusals in a row while turning (0.3 s at 20 Hz).
    skid_change_compass_rejects: int = 6
    #: The lever arm counts as learnt once both axes' 1-sigma are below this (m).
    lever_arm_learnt_sigma_m: float = 0.005
    #: GPS latency prior: the middle of what a serial RTK receiver shows (0–0.1 s), ± half of it.
    initial_latency_s: float = 0.05
    initial_latency_sigma_s: float = 0.05
    #: Latency the filter allows (s).
    max_latency_s: float = 0.5
    #: Process noise: odometry speed error (fraction of speed), yaw-rate error (rad/s),
    #: random walks of b (rad/√s), s and k (1/√s).
    speed_noise_fraction: float = 0.03
    yaw_rate_noise_radps: float = 0.02
    #: ... plus this fraction of the yaw rate: skid changes with the ground (mud) and is worst
    #: in tight turns, where the heading must follow the compass and GPS course quickly.
    yaw_rate_noise_fraction: float = 0.05
    bias_walk: float = math.radians(0.02)
    #: The skid changes with the ground, so its random walk is per metre driven (1/√m), and on
    #: a straight it cannot be seen (no yaw rate to scale): its spread must grow there, or a
    #: skid learnt in mud stays confidently wrong on the straight after it and the law,
    #: dividing by it, oscillates (±0.25 m in study draws). Standing still, nothing changes.
    yaw_scale_walk_per_m: float = 0.021
    speed_scale_walk: float = 0.002
    #: Random walks of the lever arm (m/√s) and the latency (s/√s): nearly constants.
    antenna_walk: float = 0.0002
    latency_walk: float = 0.0005
    #: World-frame drift: prior (m/s, per axis) and random walk (m/s/√s).
    drift_sigma_mps: float = 0.01
    drift_walk: float = 0.0003
    #: The drift is corrected only below this odometry speed (m/s): moving, it is one with a
    #: heading or speed-scale error; nearly still, the GPS velocity is the drift itself.
    drift_max_speed_mps: float = 0.5
    #: Odometry time jumping ahead by more than this (or running back) is a clock step (s).
    clock_step_s: float = 0.4
    #: Stored states for late measurements (s).
    history_s: float = 0.6
    #: GPS velocity carries heading information above this speed (m/s).
    moving_speed_mps: float = 0.2

    def __post_init__(self) -> None:
        for name in ("half_track_m", "gps_sigma_m", "gps_velocity_sigma_mps", "compass_sigma_rad"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"FusionParams.{name} must be > 0, got {getattr(self, name)!r}")
        if not (self.compass_gate > 0 and self.gps_gate > 0 and self.history_s > 0):
            raise ValueError("FusionParams: gates and history_s must be > 0")
        for name in (
            "antenna_sigma_m",
            "lever_arm_learnt_sigma_m",
            "initial_latency_sigma_s",
            "max_latency_s",
            "clock_step_s",
        ):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"FusionParams.{name} must be > 0, got {getattr(self, name)!r}")
        if not 0.0 <= self.initial_latency_s <= self.max_latency_s:
            raise ValueError(
                f"FusionParams.initial_latency_s {self.initial_latency_s!r} is not in "
                f"[0, max_latency_s]"
            )


@dataclass(frozen=True, slots=True)
class FusionEstimate(Estimate):
    """The estimate plus the filter's own figures (for tests and plots; controllers read only
    the Estimate fields)."""

    #: Estimated compass bias (rad) and its 1-sigma spread.
    compass_bias_rad: float = 0.0
    compass_bias_sigma_rad: float = math.inf
    #: 1-sigma heading spread (rad).
    heading_sigma_rad: float = math.inf
    #: 1-sigma spreads of the lever arm (m, per axis) and of the latency (s).
    antenna_sigma_m: tuple[float, float] = (math.inf, math.inf)
    gps_latency_sigma_s: float = math.inf


@dataclass(frozen=True, slots=True)
class GpsInnovation:
    """One GPS update as the configuration monitor sees it (innovations normalised to sigmas)."""

    along_position: float
    across_position: float
    along_velocity: float
    across_velocity: float
    nis: float
    accepted: bool
    speed_mps: float
    yaw_rate_radps: float


@dataclass(frozen=True, slots=True)
class _Fix:
    """A fix and the envelope time it was placed from (its robot time + the latency used)."""

    m: PositionMeasurement
    t_envelope_s: float


@dataclass(frozen=True, slots=True)
class _Stored:
    t_s: float
    x_m: float
    y_m: float
    heading_rad: float
    v_odo_mps: float
    omega_odo_radps: float


def _position_sigma(mode: int, p: FusionParams) -> float:
    if mode == MODE_RTK_FIXED:
        return p.gps_sigma_m
    if mode == MODE_RTK_FLOAT:
        return p.gps_sigma_m * 10.0
    return p.gps_sigma_m * 100.0


class FusionEstimator:
    """The EKF above behind the Estimator interface (time always given, never read)."""

    name = "fusion"

    def __init__(self, params: FusionParams | None = None) -> None:
        self.params = params if params is not None else FusionParams()
        self.reset()

    # --- lifecycle ----------------------------------------------------------------------------
    def reset(self) -> None:
        p = self.params
        self._x: Vector = np.zeros(N_STATE)
        self._x[IS] = 1.0
        self._x[IK] = 1.0
        self._x[IAX], self._x[IAY] = p.antenna_m
        self._x[IL] = p.initial_latency_s
        self._P: Matrix = np.eye(N_STATE)
        self._P[IAX, IAX] = self._P[IAY, IAY] = p.antenna_sigma_m**2
        self._P[IL, IL] = p.initial_latency_sigma_s**2
        self._P[IDX, IDX] = self._P[IDY, IDY] = p.drift_sigma_mps**2
        self._initialised = False
        self._t = -math.inf
        self._v_odo = 0.0
        self._w_odo = 0.0
        self._t_odo = -math.inf
        self._odo_period = 0.0
        self._first_fix: _Fix | None = None
        self._first_heading: HeadingMeasurement | None = None
        self._pending: list[tuple[float, int, _Fix | HeadingMeasurement]] = []
        self._seq = 0
        self._history: deque[_Stored] = deque()
        self._t_position = -math.inf
        self._t_heading = -math.inf
        self._t_compass = -math.inf  # arrival time of the last accepted compass heading
        self._mode = MODE_NO_FIX
        self._satellites = 0
        self._compass_rejects = 0
        self._gps_rejects = 0
        #: Counters for tests and diagnostics.
        self.compass_rejected = 0
        self.compass_accepted = 0
        self.gps_rejected = 0
        self.gps_accepted = 0
        self.clock_steps = 0
        #: The last GPS update: normalised innovations (position along, across the heading;
        #: velocity along, across) and the vehicle's speed and yaw rate then; the last compass
        #: innovation (rad) and whether it was accepted. For the chain's configuration monitor.
        self.last_gps: GpsInnovation | None = None
        self.last_compass: tuple[float, bool] | None = None
        self.monitor = ConfigMonitor()

    # --- measurements -------------------------------------------------------------------------
    def on_position(self, m: PositionMeasurement, t_arrival_s: float) -> None:
        if m.position_mode == MODE_NO_FIX:
            return
        # m.t_s was placed with the latency reported now: keep the envelope time it came from,
        # so the latency learnt later moves the fix with it.
        fix = _Fix(m, m.t_s + float(self._x[IL]))
        if not self._initialised:
            self._first_fix = fix
            self._try_initialise()
            return
        self._queue(fix, m.t_s)

    def on_heading(self, m: HeadingMeasurement, t_arrival_s: float) -> None:
        if not self._initialised:
            self._first_heading = m
            self._try_initialise()
            return
        self._queue(m, m.t_s)

    def on_odometry(self, m: OdometryMeasurement, t_arrival_s: float) -> None:
        v = (m.v_left_mps + m.v_right_mps) * 0.5
        w = (m.v_right_mps - m.v_left_mps) / (2.0 * self.params.half_track_m)
        if self._initialised and math.isfinite(self._t_odo):
            span = m.t_s - self._t_odo
            if span < 0.0 or span > self.params.clock_step_s:
                self._rebase(span - self._odo_period)
                span = m.t_s - self._t_odo
            elif span > 0.0:
                self._odo_period = span
        if self._initialised:
            v0, w0, t0 = self._v_odo, self._w_odo, self._t_odo
            span = m.t_s - t0

            def input_at(t: float) -> tuple[float, float]:
                if not span > 0.0 or not math.isfinite(t0):
                    return v, w
                f = min(1.0, max(0.0, (t - t0) / span))
                return v0 + (v - v0) * f, w0 + (w - w0) * f

            self._pending.sort(key=lambda e: (e[0], e[1]))
            while self._pending and self._pending[0][0] <= m.t_s:
                t_m, _, meas = self._pending.pop(0)
                if t_m > self._t:
                    self._propagate_to(t_m, input_at)
                    # The input of the state's own time, for the GPS velocity prediction.
                    self._v_odo, self._w_odo = input_at(t_m)
                    self._store()
                self._apply(meas)
            self._propagate_to(m.t_s, input_at)
        self._v_odo, self._w_odo, self._t_odo = v, w, m.t_s
        if self._initialised:
            self._store()

    def _rebase(self, shift_s: float) -> None:
        """The robot's clock stepped by shift_s: move every stored time with it."""
        self.clock_steps += 1
        self._t += shift_s
        self._t_odo += shift_s
        self._t_position += shift_s
        self._t_heading += shift_s
        self._t_compass += shift_s
        self._history = deque(replace(h, t_s=h.t_s + shift_s) for h in self._history)
        # What is pending was stamped on one clock or the other: drop it (one cycle at most).
        self._pending.clear()

    def _queue(self, m: _Fix | HeadingMeasurement, t_s: float) -> None:
        if t_s <= self._t:
            self._apply(m)  # late: against the stored state of its time
        else:
            self._seq += 1
            self._pending.append((t_s, self._seq, m))

    # --- initialisation -----------------------------------------------------------------------
    def _try_initialise(self) -> None:
        first, head = self._first_fix, self._first_heading
        if first is None or head is None:
            return
        fix = first.m
        p = self.params
        th = head.heading_rad
        ax, ay = p.antenna_m
        c, s = math.cos(th), math.sin(th)
        x = fix.x_m - (c * ax - s * ay)
        y = fix.y_m - (s * ax + c * ay)
        self._x = np.array([x, y, th, 0.0, 1.0, 1.0, ax, ay, self._x[IL], 0.0, 0.0])
        sb = p.initial_bias_sigma_rad
        sc = p.compass_sigma_rad
        sa = p.antenna_sigma_m
        P = np.zeros((N_STATE, N_STATE))
        lever = math.hypot(ax, ay)
        pos_var = _position_sigma(fix.position_mode, p) ** 2 + (lever * sb) ** 2 + sa * sa
        P[IX, IX] = P[IY, IY] = pos_var
        # The centre is the fix minus R(θ)·a: a lever arm error moves it the other way.
        P[IX, IAX] = P[IAX, IX] = -c * sa * sa
        P[IX, IAY] = P[IAY, IX] = s * sa * sa
        P[IY, IAX] = P[IAX, IY] = -s * sa * sa
        P[IY, IAY] = P[IAY, IY] = -c * sa * sa
        P[IAX, IAX] = P[IAY, IAY] = sa * sa
        # The compass knows θ + b well; θ alone only to the bias's spread.
        P[ITH, ITH] = sb * sb + sc * sc
        P[IB, IB] = sb * sb
        P[ITH, IB] = P[IB, ITH] = -sb * sb
        P[IS, IS] = p.initial_yaw_scale_sigma**2
        P[IK, IK] = p.initial_speed_scale_sigma**2
        P[IL, IL] = p.initial_latency_sigma_s**2
        P[IDX, IDX] = P[IDY, IDY] = p.drift_sigma_mps**2
        self._P = P
        self._t = max(fix.t_s, head.t_s)
        self._t_position = fix.t_s
        self._t_heading = head.t_s
        self._t_compass = head.t_s
        self._mode = fix.position_mode
        self._satellites = fix.satellites
        self._initialised = True
        self._history.clear()
        self._store()

    # --- prediction ---------------------------------------------------------------------------
    def _propagate_to(self, t_end: float, input_at: Callable[[float], tuple[float, float]]) -> None:
        dt = t_end - self._t
        if not dt > 0.0:
            return
        va, wa = input_at(self._t)
        vb, wb = input_at(t_end)
        self._predict((va + vb) * 0.5, (wa + wb) * 0.5, dt)
        self._t = t_end

    def _predict(self, v: float, w: float, dt: float) -> None:
        p = self.params
        X = self._x
        th, s, k = X[ITH], X[IS], X[IK]
        dth = s * w * dt
        thm = th + dth * 0.5
        cm, sm = math.cos(thm), math.sin(thm)
        X[IX] += (k * v * cm + X[IDX]) * dt
        X[IY] += (k * v * sm + X[IDY]) * dt
        X[ITH] = wrap_angle(th + dth)
        F = np.eye(N_STATE)
        F[IX, ITH] = -k * v * sm * dt
        F[IY, ITH] = k * v * cm * dt
        F[IX, IS] = -k * v * sm * w * dt * dt * 0.5
        F[IY, IS] = k * v * cm * w * dt * dt * 0.5
        F[IX, IK] = v * cm * dt
        F[IY, IK] = v * sm * dt
        F[ITH, IS] = w * dt
        F[IX, IDX] = F[IY, IDY] = dt
        q = np.zeros(N_STATE)
        sv = p.speed_noise_fraction * abs(v) + 0.005
        q[IX] = q[IY] = (sv * dt) ** 2 + 1e-8 * dt
        q[ITH] = (p.yaw_rate_noise_radps + p.yaw_rate_noise_fraction * abs(s * w)) ** 2 * dt
        q[IB] = p.bias_walk**2 * dt
        q[IS] = p.yaw_scale_walk_per_m**2 * abs(k * v) * dt
        q[IK] = p.speed_scale_walk**2 * dt
        q[IAX] = q[IAY] = p.antenna_walk**2 * dt
        q[IL] = p.latency_walk**2 * dt
        q[IDX] = q[IDY] = p.drift_walk**2 * dt
        self._P = F @ self._P @ F.T + np.diag(q)

    def _store(self) -> None:
        X = self._x
        self._history.append(_Stored(self._t, X[IX], X[IY], X[ITH], self._v_odo, self._w_odo))
        while self._history and self._history[0].t_s < self._t - self.params.history_s:
            self._history.popleft()

    def _state_at(self, t: float) -> _Stored:
        """The stored (predicted) state at t: interpolated, or the current one."""
        if t >= self._t or not self._history:
            X = self._x
            return _Stored(self._t, X[IX], X[IY], X[ITH], self._v_odo, self._w_odo)
        h = self._history
        times = [e.t_s for e in h]
        i = bisect_left(times, t)
        if i == 0:
            return h[0]
        if i >= len(h):
            a = h[-1]
            X = self._x
            b = _Stored(self._t, X[IX], X[IY], X[ITH], self._v_odo, self._w_odo)
        else:
            a, b = h[i - 1], h[i]
        span = b.t_s - a.t_s
        f = (t - a.t_s) / span if span > 0 else 1.0
        return _Stored(
            t,
            a.x_m + (b.x_m - a.x_m) * f,
            a.y_m + (b.y_m - a.y_m) * f,
            wrap_angle(a.heading_rad + wrap_angle(b.heading_rad - a.heading_rad) * f),
            a.v_odo_mps + (b.v_odo_mps - a.v_odo_mps) * f,
            a.omega_odo_radps + (b.omega_odo_radps - a.omega_odo_radps) * f,
        )

    # --- updates ------------------------------------------------------------------------------
    def _apply(self, m: _Fix | HeadingMeasurement) -> None:
        if isinstance(m, _Fix):
            self._update_gps(m)
        else:
            self._update_compass(m)

    def _update(
        self,
        innov: Vector,
        H: Matrix,
        R: Matrix,
        gate: float,
        frozen: tuple[int, ...] = (),
        frozen_above_nis: float = math.inf,
        frozen_if_surprising: tuple[int, ...] = (),
    ) -> tuple[bool, float]:
        """A gated update; returns (accepted, normalised innovation squared).

        `frozen` states (and `frozen_if_surprising` ones when the NIS per component exceeds
        `frozen_above_nis`) are considered but not corrected (a Schmidt update: their rows of
        the gain are zero; the Joseph form keeps the covariance right for any gain).
        """
        P = self._P
        PHt = P @ H.T
        S = H @ PHt + R
        Sinv = np.linalg.inv(S)
        nis = float(innov @ Sinv @ innov)
        if nis > gate * gate * len(innov):
            return False, nis
        K = PHt @ Sinv
        if nis > frozen_above_nis * len(innov):
            frozen = frozen + frozen_if_surprising
        for i in frozen:
            K[i, :] = 0.0
        self._x = self._x + K @ innov
        self._x[ITH] = wrap_angle(self._x[ITH])
        self._x[IL] = min(self.params.max_latency_s, max(0.0, self._x[IL]))
        IKH = np.eye(N_STATE) - K @ H
        self._P = IKH @ P @ IKH.T + K @ R @ K.T  # Joseph form: stays symmetric positive
        return True, nis

    def _update_compass(self, m: HeadingMeasurement) -> None:
        p = self.params
        st = self._state_at(m.t_s)
        innov = np.array([wrap_angle(m.heading_rad - (st.heading_rad + self._x[IB]))])
        H = np.zeros((1, N_STATE))
        H[0, ITH] = 1.0
        H[0, IB] = 1.0
        forced = self._compass_rejects >= p.max_consecutive_rejects
        sigma = p.compass_sigma_rad * (5.0 if forced else 1.0)
        R = np.array([[sigma * sigma]])
        accepted, _ = self._update(innov, H, R, math.inf if forced else p.compass_gate)
        if (
            not accepted
            and abs(st.omega_odo_radps) >= p.lever_arm_min_yaw_rate_radps
            and self._compass_rejects + 1 >= p.skid_change_compass_rejects
        ):
            # Refused this long in a turn: the ground changed (into or out of mud) and the
            # heading, predicted with the old skid, ran off. Re-open the skid and the heading
            # so the compass is taken back before the heading failsafe trips (0.5 s); a degauss
            # spike is shorter than this, and a stuck compass going straight still stops.
            self._P[IS, IS] = max(self._P[IS, IS], p.skid_change_sigma**2)
            self._P[ITH, ITH] += float(innov[0]) ** 2 / 4.0
            accepted, _ = self._update(innov, H, R, p.compass_gate)
        self.last_compass = (float(innov[0]), accepted and not forced)
        self.monitor.on_compass(
            m.t_s, float(self._x[IK]) * st.v_odo_mps, refused=not (accepted and not forced)
        )
        if accepted:
            self._compass_rejects = 0
            self.compass_accepted += 1
            self._t_heading = max(self._t_heading, m.t_s)
            self._t_compass = max(self._t_compass, m.t_s)
        else:
            self._compass_rejects += 1
            self.compass_rejected += 1

    def _antenna_prediction(self, t: float) -> tuple[_Stored, Vector, float, float]:
        """The state at t, the antenna's predicted (x, y, vx, vy) then, and (fwd, lat) speeds."""
        st = self._state_at(t)
        X = self._x
        ax, ay = X[IAX], X[IAY]
        c, s = math.cos(st.heading_rad), math.sin(st.heading_rad)
        fwd = X[IK] * st.v_odo_mps - X[IS] * st.omega_odo_radps * ay
        lat = X[IS] * st.omega_odo_radps * ax
        h = np.array(
            [
                st.x_m + c * ax - s * ay,
                st.y_m + s * ax + c * ay,
                c * fwd - s * lat + X[IDX],
                s * fwd + c * lat + X[IDY],
            ]
        )
        return st, h, fwd, lat

    def _update_gps(self, fix: _Fix) -> None:
        p = self.params
        m = fix.m
        X = self._x
        t_fix = fix.t_envelope_s - X[IL]
        st, h, fwd, lat = self._antenna_prediction(t_fix)
        # The velocity's rate of change, for its sensitivity to the latency.
        dt_h = 0.05
        _, h_before, _, _ = self._antenna_prediction(t_fix - dt_h)
        accel = (h[2:] - h_before[2:]) / dt_h
        ax, ay = X[IAX], X[IAY]
        c, s = math.cos(st.heading_rad), math.sin(st.heading_rad)
        w = X[IS] * st.omega_odo_radps
        zvx = m.speed_mps * math.cos(m.course_rad)
        zvy = m.speed_mps * math.sin(m.course_rad)
        innov = np.array([m.x_m, m.y_m, zvx, zvy]) - h
        H = np.zeros((4, N_STATE))
        H[0, IX] = 1.0
        H[1, IY] = 1.0
        H[0, ITH] = -s * ax - c * ay
        H[1, ITH] = c * ax - s * ay
        H[2, ITH] = -s * fwd - c * lat
        H[3, ITH] = c * fwd - s * lat
        dfwd_dk, dfwd_ds = st.v_odo_mps, -st.omega_odo_radps * ay
        dlat_ds = st.omega_odo_radps * ax
        H[2, IDX] = H[3, IDY] = 1.0
        H[2, IK] = c * dfwd_dk
        H[3, IK] = s * dfwd_dk
        H[2, IS] = c * dfwd_ds - s * dlat_ds
        H[3, IS] = s * dfwd_ds + c * dlat_ds
        # Lever arm: position R(θ)·a, velocity R(θ)·(−ω·a_y, ω·a_x).
        H[0, IAX], H[1, IAX] = c, s
        H[0, IAY], H[1, IAY] = -s, c
        H[2, IAX], H[3, IAX] = -s * w, c * w
        H[2, IAY], H[3, IAY] = -c * w, -s * w
        # Latency: the fix was taken at t_envelope − L, so a larger L is an earlier state.
        H[0, IL], H[1, IL] = -h[2], -h[3]
        H[2, IL], H[3, IL] = -accel[0], -accel[1]
        scale = _position_sigma(m.position_mode, p) / p.gps_sigma_m
        sp = p.gps_sigma_m * scale
        sv = p.gps_velocity_sigma_mps * scale
        forced = self._gps_rejects >= p.max_consecutive_rejects
        if forced:
            sp, sv = sp * 10.0, sv * 10.0
        R = np.diag([sp * sp, sp * sp, sv * sv, sv * sv])
        S_pos = (H @ self._P @ H.T + R)[:2, :2]
        # Going straight the lever arm cannot be told from the centre's position: what it would
        # pick up there is other states' error, so it is only corrected in turns.
        lever: tuple[int, ...] = (IAX, IAY)
        frozen = lever if abs(w) < p.lever_arm_min_yaw_rate_radps else ()
        if abs(st.v_odo_mps) > p.drift_max_speed_mps:
            frozen = (*frozen, IDX, IDY)
        accepted, nis = self._update(
            innov, H, R, math.inf if forced else p.gps_gate, frozen, p.lever_arm_max_nis, lever
        )
        # Innovations in the vehicle frame, normalised by their predicted spread.
        along_p = c * innov[0] + s * innov[1]
        across_p = -s * innov[0] + c * innov[1]
        along_v = c * innov[2] + s * innov[3]
        across_v = -s * innov[2] + c * innov[3]
        sig_p = math.sqrt(max(0.5 * (S_pos[0, 0] + S_pos[1, 1]), 1e-12))
        self.last_gps = GpsInnovation(
            float(along_p / sig_p),
            float(across_p / sig_p),
            float(along_v / max(sv, 1e-9)),
            float(across_v / max(sv, 1e-9)),
            nis,
            accepted and not forced,
            float(X[IK] * st.v_odo_mps),
            float(w),
        )
        self.monitor.on_gps(t_fix, float(X[IK] * st.v_odo_mps), float(along_p), accepted)
        self._evaluate_monitor(t_fix)
        turning = abs(w) >= p.lever_arm_min_yaw_rate_radps
        if turning and nis > p.skid_change_nis * len(innov):
            self._P[IS, IS] = max(self._P[IS, IS], p.skid_change_sigma**2)
        if accepted:
            self._gps_rejects = 0
            self.gps_accepted += 1
            self._t_position = max(self._t_position, m.t_s)
            if abs(st.v_odo_mps) > p.moving_speed_mps or m.speed_mps > p.moving_speed_mps:
                self._t_heading = max(self._t_heading, m.t_s)
            self._mode = m.position_mode
            self._satellites = m.satellites
        else:
            self._gps_rejects += 1
            self.gps_rejected += 1

    def _evaluate_monitor(self, t_s: float) -> None:
        p = self.params
        X, P = self._x, self._P
        cx, cy = p.antenna_m
        L = float(X[IL])
        self.monitor.evaluate(
            Learnt(
                t_s,
                float(X[IK]),
                math.sqrt(max(P[IK, IK], 0.0)),
                math.hypot(float(X[IAX]) - cx, float(X[IAY]) - cy),
                max(P[IAX, IAX], P[IAY, IAY]) < p.lever_arm_learnt_sigma_m**2,
                L,
                math.sqrt(max(P[IL, IL], 0.0)),
                not 1e-3 < L < p.max_latency_s - 1e-3,
                float(X[IB]),
                math.sqrt(max(P[IB, IB], 0.0)),
            )
        )

    # --- output -------------------------------------------------------------------------------
    def estimate(self, t_s: float) -> FusionEstimate:
        p = self.params
        X = self._x
        P = self._P
        if not self._initialised:
            return FusionEstimate(
                t_s,
                0.0,
                0.0,
                0.0,
                0.0,
                0.0,
                math.inf,
                math.inf,
                MODE_NO_FIX,
                0,
                compass_age_s=math.inf,
                yaw_rate_scale=1.0,
                yaw_rate_scale_sigma=p.initial_yaw_scale_sigma,
                antenna_m=p.antenna_m,
                gps_latency_s=float(X[IL]),
            )
        v = X[IK] * self._v_odo
        w = X[IS] * self._w_odo
        dt = max(0.0, t_s - self._t)
        th = X[ITH] + w * dt * 0.5
        x = X[IX] + (v * math.cos(th) + X[IDX]) * dt
        y = X[IY] + (v * math.sin(th) + X[IDY]) * dt
        sax = math.sqrt(max(P[IAX, IAX], 0.0))
        say = math.sqrt(max(P[IAY, IAY], 0.0))
        return FusionEstimate(
            t_s,
            float(x),
            float(y),
            wrap_angle(float(X[ITH] + w * dt)),
            float(v),
            float(w),
            t_s - self._t_position,
            t_s - self._t_heading,
            self._mode,
            self._satellites,
            compass_age_s=t_s - self._t_compass,
            yaw_rate_scale=float(X[IS]),
            yaw_rate_scale_sigma=math.sqrt(max(P[IS, IS], 0.0)),
            speed_scale=float(X[IK]),
            antenna_m=(float(X[IAX]), float(X[IAY])),
            lever_arm_learnt=max(sax, say) < p.lever_arm_learnt_sigma_m,
            gps_latency_s=float(X[IL]),
            config_suspect=self.monitor.suspect,
            compass_bias_rad=float(X[IB]),
            compass_bias_sigma_rad=math.sqrt(max(P[IB, IB], 0.0)),
            heading_sigma_rad=math.sqrt(max(P[ITH, ITH], 0.0)),
            antenna_sigma_m=(sax, say),
            gps_latency_sigma_s=math.sqrt(max(P[IL, IL], 0.0)),
        )
