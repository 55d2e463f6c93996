"""The runtime's one clock: wall time on the robot, a scaled tick clock in simulation.

A scaled clock advances only when ticked, by min(N × wall time elapsed, one control period), so a
starved process slows the simulated world rather than skipping time.
"""

from __future__ import annotations

import time
from typing import Protocol

from altar.estimation.clock import DAY_S


class Clock(Protocol):
    """Robot time in seconds (monotonic)."""

    time_scale: float

    def now(self) -> float: ...

    def tick(self) -> float:
        """Advance (if the clock is tick-driven) and return the robot seconds elapsed."""
        ...


class WallClock:
    """The real robot's clock: monotonic wall seconds since start."""

    time_scale = 1.0

    def __init__(self) -> None:
        self._t0 = time.monotonic()
        self._last = 0.0

    def now(self) -> float:
        return time.monotonic() - self._t0

    def tick(self) -> float:
        t = self.now()
        dt, self._last = t - self._last, t
        return dt


class ScaledClock:
    """Robot time running `time_scale` times faster than the wall, advanced on each tick."""

    def __init__(self, time_scale: float, max_step_s: float) -> None:
        if not time_scale > 0:
            raise ValueError(f"time scale {time_scale!r} must be > 0")
        if not max_step_s > 0:
            raise ValueError(f"max step {max_step_s!r} must be > 0 s")
        self.time_scale = float(time_scale)
        self.max_step_s = max_step_s
        self._t = 0.0
        self._wall = time.monotonic()

    def now(self) -> float:
        return self._t

    def tick(self) -> float:
        wall = time.monotonic()
        dt = min(self.time_scale * (wall - self._wall), self.max_step_s)
        self._wall = wall
        self._t += dt
        return dt


def gps_epoch_for(robot_minus_gps_s: float) -> float:
    """The simulated receiver's UTC time of day at world time 0 that puts the robot's clock
    `robot_minus_gps_s` off GPS time (wrapped per day).

    A simulated robot's clock (ScaledClock) reads the world's true time; a real robot's clock is
    offset from GPS time, so the simulation moves the receiver's epoch instead: with this epoch
    robot clock − GPS time of day ≡ robot_minus_gps_s (mod one day).
    """
    return (-robot_minus_gps_s) % DAY_S
