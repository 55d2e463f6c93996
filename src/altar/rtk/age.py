"""Correction age and loss, sans-IO: the robot time of the last forwarded RTCM frame; losing
them for `timeout_s` is system error 0x0C, raised once until corrections flow again."""

from __future__ import annotations

import math


class CorrectionMonitor:
    def __init__(self, timeout_s: float) -> None:
        if not (timeout_s > 0 and math.isfinite(timeout_s)):
            raise ValueError(f"correction timeout {timeout_s!r} must be > 0 s")
        self.timeout_s = timeout_s
        self.last_t_s: float | None = None
        self.frames = 0
        self._lost = False

    def on_frame(self, t_s: float) -> None:
        self.last_t_s = t_s
        self.frames += 1
        self._lost = False

    def age_s(self, t_s: float) -> float:
        """Seconds since the last frame; NaN before the first (as Diagnostics reports it)."""
        return math.nan if self.last_t_s is None else max(0.0, t_s - self.last_t_s)

    def flowing(self, t_s: float) -> bool:
        return self.last_t_s is not None and t_s - self.last_t_s <= self.timeout_s

    def check(self, t_s: float) -> bool:
        """True once when corrections that were flowing have been silent for the timeout."""
        if self.last_t_s is None or self._lost or self.flowing(t_s):
            return False
        self._lost = True
        return True
