"""Which configured setting the filter's own evidence says is wrong (Diagnostics `suspect`).

Pure and conservative: a setting is suspect only when what the filter learnt, or what it keeps
refusing, lies far outside what a correct configuration explains, and stays so for `persist_s`.
The first suspect found is kept (latched) until reset: the operator must see it, not a flicker.

- Antenna position: the lever arm learnt in turns lies further than `antenna_m` from the
  configured one.
- Wheel factor: the learnt true/odometry speed scale is off 1 by more than `speed_scale`.
- Clock / latency: the learnt latency is beyond what a serial receiver shows, or, with the
  latency at its bound, the along-track position innovations still grow with the speed (a fix
  placed at the wrong time lags by speed × error).
- Compass calibration: the compass is refused most of the time while moving with good GPS (a
  heading-dependent error the bias cannot follow), or its learnt bias is implausibly large.

Codes are the protocol's Diagnostics `suspect` (protocol.md v1.1), the `Suspect` enum below.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from enum import IntEnum


class Suspect(IntEnum):
    """Diagnostics `suspect` (protocol.md, version 1.1): the setting the chain suspects."""

    NONE = 0
    ANTENNA_POSITION = 1
    WHEEL_FACTOR = 2
    CLOCK_LATENCY = 3
    COMPASS_CALIBRATION = 4


@dataclass(frozen=True, slots=True)
class MonitorParams:
    """Thresholds: each several times what a correct configuration shows (SI units)."""

    #: A condition must hold this long (s) before its setting is suspect; the speed scale
    #: longer, as it also absorbs, for a few seconds, what a wrong latency does while the
    #: vehicle speeds up (the latency is then the one to name).
    persist_s: float = 5.0
    wheel_factor_persist_s: float = 10.0
    #: Learnt lever arm further than this from the configured one (m); 4× the tape prior.
    antenna_m: float = 0.08
    #: |learnt speed scale − 1| above this, once known to `speed_scale_sigma`.
    speed_scale: float = 0.1
    speed_scale_sigma: float = 0.02
    #: Learnt latency above this (s), once known to `latency_sigma_s`: 2.5 × a serial RTK
    #: receiver's 0.1 s.
    latency_s: float = 0.25
    latency_sigma_s: float = 0.02
    #: Along-track innovation slope against speed (s) beyond which fix times are wrong.
    along_slope_s: float = 0.03
    #: Compass: share refused over `compass_window_s` while moving with good GPS.
    compass_refused: float = 0.5
    compass_window_s: float = 5.0
    #: Compass: |learnt bias| above this (rad), once known to `bias_sigma_rad`.
    bias_rad: float = math.radians(15.0)
    bias_sigma_rad: float = math.radians(2.0)
    #: Window of GPS innovations for the along-track slope (s) and the speed that counts as
    #: moving (m/s).
    gps_window_s: float = 10.0
    moving_mps: float = 0.3


@dataclass(frozen=True, slots=True)
class Learnt:
    """What the filter knows now, with its 1-sigma spreads."""

    t_s: float
    speed_scale: float
    speed_scale_sigma: float
    antenna_offset_m: float  # distance of the learnt lever arm from the configured one
    lever_arm_learnt: bool
    latency_s: float
    latency_sigma_s: float
    latency_at_bound: bool
    bias_rad: float
    bias_sigma_rad: float


class ConfigMonitor:
    """Fed each GPS and compass update and the learnt state; `suspect` is the latched code."""

    def __init__(self, params: MonitorParams | None = None) -> None:
        self.params = params if params is not None else MonitorParams()
        self.reset()

    def reset(self) -> None:
        self.suspect = Suspect.NONE
        self._since: dict[int, float] = {}
        # (t, speed m/s, along-track position innovation m) of moving GPS updates.
        self._along: deque[tuple[float, float, float]] = deque()
        # (t, refused) of compass updates while moving with good GPS.
        self._compass: deque[tuple[float, bool]] = deque()
        self._gps_good_until = -math.inf

    def on_gps(self, t_s: float, speed_mps: float, along_m: float, accepted: bool) -> None:
        p = self.params
        if accepted:
            self._gps_good_until = t_s + 0.5
        if abs(speed_mps) >= p.moving_mps:
            self._along.append((t_s, speed_mps, along_m))
        while self._along and self._along[0][0] < t_s - p.gps_window_s:
            self._along.popleft()

    def on_compass(self, t_s: float, speed_mps: float, refused: bool) -> None:
        p = self.params
        if abs(speed_mps) >= p.moving_mps and t_s <= self._gps_good_until:
            self._compass.append((t_s, refused))
        while self._compass and self._compass[0][0] < t_s - p.compass_window_s:
            self._compass.popleft()

    def along_slope_s(self) -> float:
        """Least-squares slope of along-track innovation against speed (s); 0 when the speeds
        in the window do not spread enough to tell."""
        n = len(self._along)
        if n < 40:
            return 0.0
        sv = sum(v for _, v, _ in self._along) / n
        se = sum(e for _, _, e in self._along) / n
        var = sum((v - sv) ** 2 for _, v, _ in self._along) / n
        if var < 0.1:  # speeds within about ±0.3 m/s: slope and offset cannot be told apart
            return 0.0
        cov = sum((v - sv) * (e - se) for _, v, e in self._along) / n
        return cov / var

    def evaluate(self, learnt: Learnt) -> Suspect:
        """Update the persistence timers; returns the latched code."""
        if self.suspect != Suspect.NONE:
            return self.suspect
        p = self.params
        refused = [r for _, r in self._compass]
        compass_bad = (
            len(refused) >= 20
            and self._compass[-1][0] - self._compass[0][0] >= 0.8 * p.compass_window_s
            and sum(refused) > p.compass_refused * len(refused)
        )
        conditions = {
            Suspect.ANTENNA_POSITION: learnt.lever_arm_learnt
            and learnt.antenna_offset_m > p.antenna_m,
            Suspect.WHEEL_FACTOR: learnt.speed_scale_sigma < p.speed_scale_sigma
            and abs(learnt.speed_scale - 1.0) > p.speed_scale,
            Suspect.CLOCK_LATENCY: (
                learnt.latency_sigma_s < p.latency_sigma_s and learnt.latency_s > p.latency_s
            )
            or (learnt.latency_at_bound and abs(self.along_slope_s()) > p.along_slope_s),
            Suspect.COMPASS_CALIBRATION: compass_bad
            or (learnt.bias_sigma_rad < p.bias_sigma_rad and abs(learnt.bias_rad) > p.bias_rad),
        }
        for code, holds in conditions.items():
            if not holds:
                self._since.pop(code, None)
                continue
            since = self._since.setdefault(code, learnt.t_s)
            persist = p.wheel_factor_persist_s if code == Suspect.WHEEL_FACTOR else p.persist_s
            if learnt.t_s - since >= persist and self.suspect == Suspect.NONE:
                self.suspect = code
        return self.suspect
