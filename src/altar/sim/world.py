"""The one world model: true vehicle dynamics and every sensor disturbance of simulation.md.

`altar sim` steps it in-process and reads measurements as values; the device emulators of
`altar robot` read the same measurements and write them as the devices' bytes. Only the world
knows the truth; the onboard chain sees measurements alone.
"""

from __future__ import annotations

import math
import random
from collections import deque
from dataclasses import dataclass, field, replace

from altar.geo import LocalFrame, heading_rad_to_compass_deg
from altar.sim.scenario import Interval, Scenario
from altar.vehicle.dynamics import VehicleState, step
from altar.vehicle.params import ROBUROC4, VehicleParams

#: Dynamics integration step (s): 100 Hz, as simulation.md asks at least.
DYNAMICS_DT_S = 0.01
#: Antenna height the simulated receiver reports (m above the ellipsoid).
SIM_ALTITUDE_M = 42.0
SIM_SATELLITES = 12
#: The slope's creep acts in full from this speed of the centre (m/s) and fades out below it.
DRIFT_FULL_SPEED_MPS = 0.05


@dataclass(frozen=True, slots=True)
class GpsFix:
    """One fix of the antenna (local frame m) as the receiver would report it."""

    t_fix_s: float
    t_arrival_s: float
    x_m: float
    y_m: float
    alt_m: float
    speed_mps: float
    course_deg: float  # clockwise from true north
    position_mode: int  # 3 RTK fixed, 2 RTK float
    satellites: int
    frame: LocalFrame = field(repr=False, compare=False)

    @property
    def latlon(self) -> tuple[float, float]:
        return self.frame.to_latlon(self.x_m, self.y_m)

    @property
    def lat_deg(self) -> float:
        return self.latlon[0]

    @property
    def lon_deg(self) -> float:
        return self.latlon[1]


@dataclass(frozen=True, slots=True)
class CompassReading:
    """One compass heading (degrees clockwise from north), with what disturbs it."""

    t_s: float
    heading_deg: float
    #: The degauss deviation included in heading_deg (deg), for emulators that perturb Mx/My.
    degauss_deg: float


@dataclass(frozen=True, slots=True)
class Odometry:
    """Wheel-pair speeds as the base reports them: base units (true ÷ wheel factor) + noise."""

    t_s: float
    v_left_base_mps: float
    v_right_base_mps: float


def _inside(t: float, intervals: tuple[Interval, ...]) -> bool:
    return any(a <= t <= b for a, b in intervals)


class World:
    """True vehicle + sensors. Deterministic for a scenario's seed."""

    def __init__(
        self,
        scenario: Scenario,
        params: VehicleParams = ROBUROC4,
        *,
        apply_mount: bool = False,
        frame: LocalFrame | None = None,
    ) -> None:
        self.scenario = scenario
        self.params = params
        self.frame = frame if frame is not None else LocalFrame.at(*scenario.origin)
        s = scenario.start
        self.state = VehicleState(s.x_m, s.y_m, math.radians(s.heading_deg), s.v_mps, s.v_mps)
        self.t = 0.0
        self._steps = 0
        # A vehicle that starts moving keeps moving until the robot commands otherwise.
        self._command = (s.v_mps, 0.0)
        self._sensors = scenario.sensors
        self._vehicle = scenario.vehicle
        self._slip = scenario.vehicle.yaw_slip_at(s.x_m, s.y_m)
        self._drift = scenario.vehicle.drift_mps
        self._last_arrival = -math.inf
        # The true vehicle's wheels are what the scenario says; the model's speeds are true units.
        self._true_wheel_factor = scenario.vehicle.wheel_factor
        # Mounting misalignment only exists for the calibration of `altar robot`.
        self._mount_deg = scenario.sensors.mag_mount_deg if apply_mount else 0.0
        seed = scenario.seed
        self._rng_gps = random.Random(seed * 7919 + 1)
        self._rng_mag = random.Random(seed * 7919 + 2)
        self._rng_odo = random.Random(seed * 7919 + 3)
        self._rng_degauss = random.Random(seed * 7919 + 4)
        self._rng_jitter = random.Random(seed * 7919 + 5)
        self._degauss_signs: dict[int, float] = {}
        self._gps_k = 0
        self._mag_k = 0
        self._gps_queue: deque[GpsFix] = deque()
        self._mag_queue: deque[CompassReading] = deque()
        self._sample_sensors()

    # --- commands and time ---------------------------------------------------------------
    def set_command(self, v_mps: float, omega_radps: float) -> None:
        """The base's command in true units (m/s, rad/s CCW)."""
        self._command = (v_mps, omega_radps)

    def set_robot_command(
        self, v_mps: float, omega_radps: float, configured_wheel_factor: float
    ) -> None:
        """A command the robot computed in true units with ITS wheel factor: the base gets
        it ÷ that factor in its own units and the wheels turn that × the true factor, so a
        wrongly configured factor shows (as it does through the emulated robuBOX)."""
        k = self._true_wheel_factor / configured_wheel_factor
        self._command = (v_mps * k, omega_radps * k)

    def advance(self, t_end: float) -> None:
        """Integrate the dynamics in 10 ms steps until t_end (s), sampling sensors on the way."""
        while self.t + DYNAMICS_DT_S * 0.5 <= t_end:
            self.step()

    def step(self) -> None:
        """One dynamics step of DYNAMICS_DT_S."""
        st = step(self.state, self._command, DYNAMICS_DT_S, self.params, self._slip)
        dx, dy = self.drift_mps()
        if dx or dy:
            st = replace(st, x_m=st.x_m + dx * DYNAMICS_DT_S, y_m=st.y_m + dy * DYNAMICS_DT_S)
        self.state = st
        self._slip = self._vehicle.yaw_slip_at(st.x_m, st.y_m)
        self._steps += 1
        self.t = self._steps * DYNAMICS_DT_S
        self._sample_sensors()

    def true_speeds(self) -> tuple[float, float]:
        """True (v m/s, ω rad/s) of the centre (v along the heading; the drift is apart)."""
        return self.state.speeds(self.params.half_track_m, self._slip)

    def drift_mps(self) -> tuple[float, float]:
        """The slope's creep now (ENU m/s): while the wheels turn; it fades out below
        DRIFT_FULL_SPEED_MPS, as a vehicle standing on a slope is held by static friction."""
        dx, dy = self._drift
        v = abs(self.state.v_left_mps + self.state.v_right_mps) * 0.5
        f = min(1.0, v / DRIFT_FULL_SPEED_MPS)
        return dx * f, dy * f

    def robot_time(self, t: float) -> float:
        """The robot's clock at true (GPS) time t: offset, plus every step it has taken."""
        s = self._sensors
        r = t + s.gps_clock_offset_s
        for at, jump in s.gps_clock_steps:  # sorted; `at` is a reading of the robot's clock
            if r >= at:
                r += jump
        return r

    # --- sensors -------------------------------------------------------------------------
    def _sample_sensors(self) -> None:
        t = self.t + 1e-9
        s = self._sensors
        while self._gps_k / s.gps_rate_hz <= t:
            t_fix = self._gps_k / s.gps_rate_hz
            self._gps_k += 1
            fix = self._make_fix(t_fix)
            if not _inside(fix.t_arrival_s, s.gps_outages):
                self._gps_queue.append(fix)
        while self._mag_k / s.mag_rate_hz <= t:
            t_mag = self._mag_k / s.mag_rate_hz
            self._mag_k += 1
            if not _inside(t_mag, s.mag_outages):
                self._mag_queue.append(self._make_reading(t_mag))

    def _make_fix(self, t_fix: float) -> GpsFix:
        s = self._sensors
        st = self.state
        ax, ay = s.gps_antenna_m
        c, sn = math.cos(st.heading_rad), math.sin(st.heading_rad)
        rx, ry = c * ax - sn * ay, sn * ax + c * ay
        v, w = self.true_speeds()
        floating = _inside(t_fix, s.rtk_float)
        sigma = (s.gps_noise_m + 1e-6 * s.rtk_base_m) * (10.0 if floating else 1.0)
        g = self._rng_gps.gauss
        nx, ny = (g(0.0, sigma), g(0.0, sigma)) if sigma > 0.0 else (0.0, 0.0)
        # Antenna velocity: centre velocity plus ω × lever arm; noisy like the position.
        dx, dy = self.drift_mps()
        vx = v * c - w * ry + dx + (g(0.0, sigma) if sigma > 0.0 else 0.0)
        vy = v * sn + w * rx + dy + (g(0.0, sigma) if sigma > 0.0 else 0.0)
        speed = math.hypot(vx, vy)
        course = heading_rad_to_compass_deg(math.atan2(vy, vx)) if speed > 1e-9 else 0.0
        jitter = self._rng_jitter.uniform(0.0, s.gps_latency_jitter_s)
        # A serial line is FIFO: a fix never overtakes the one before it.
        arrival = max(t_fix + s.gps_latency_s + jitter, self._last_arrival)
        self._last_arrival = arrival
        return GpsFix(
            t_fix,
            arrival,
            st.x_m + rx + nx,
            st.y_m + ry + ny,
            SIM_ALTITUDE_M,
            speed,
            course,
            2 if floating else 3,
            SIM_SATELLITES,
            self.frame,
        )

    def degauss_deg(self, t: float) -> float:
        """The degauss deviation at time t (deg): half-sine pulses from t = period/2."""
        d = self._sensors.degauss
        if d is None:
            return 0.0
        k = math.floor((t - d.period_s / 2.0) / d.period_s)
        if k < 0:
            return 0.0
        tau = t - (d.period_s / 2.0 + k * d.period_s)
        if tau > d.duration_s:
            return 0.0
        sign = self._degauss_signs.get(k)
        if sign is None:
            # Drawn in event order so the sequence depends on the seed alone.
            for j in range(len(self._degauss_signs), k + 1):
                self._degauss_signs[j] = 1.0 if self._rng_degauss.random() < 0.5 else -1.0
            sign = self._degauss_signs[k]
        return sign * d.amplitude_deg * math.sin(math.pi * tau / d.duration_s)

    def _make_reading(self, t: float) -> CompassReading:
        s = self._sensors
        true_deg = heading_rad_to_compass_deg(self.state.heading_rad)
        noise = self._rng_mag.gauss(0.0, s.mag_noise_deg) if s.mag_noise_deg > 0 else 0.0
        dg = self.degauss_deg(t)
        # Compass degrees grow clockwise; a bias is an error added to what the compass says.
        heading = (true_deg + s.mag_bias_deg + self._mount_deg + noise + dg) % 360.0
        return CompassReading(t, heading, dg)

    def pop_gps(self) -> list[GpsFix]:
        """Fixes whose arrival time has come, oldest first."""
        out = []
        q = self._gps_queue
        while q and q[0].t_arrival_s <= self.t + 1e-9:
            out.append(q.popleft())
        return out

    def pop_compass(self) -> list[CompassReading]:
        out = list(self._mag_queue)
        self._mag_queue.clear()
        return out

    def odometry(self) -> Odometry:
        """What the base reports now: each wheel pair's speed ÷ wheel factor, plus noise."""
        n = self._sensors.odo_noise_mps
        g = self._rng_odo.gauss
        f = self._true_wheel_factor
        st = self.state
        return Odometry(
            self.t,
            st.v_left_mps / f + (g(0.0, n) if n > 0 else 0.0),
            st.v_right_mps / f + (g(0.0, n) if n > 0 else 0.0),
        )
