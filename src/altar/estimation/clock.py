"""GPS time → robot time, from the arrivals alone (pure: every call is given both times).

The robot's clock is never GPS time (a field without NTP: seconds or hours off, and it may step).
Each fix says when it was taken (GPS time t_gps) and arrives at robot time t_arrival, so

    d = wrap_day(t_arrival − t_gps) = offset + latency + jitter,   jitter ≥ 0.

Only that sum is visible. Its lower envelope (the minimum over a window) is offset + the fixed
latency: jitter only ever adds. The estimator supplies the latency (GPS against odometry motion),
so the fix's robot time is

    t_robot = t_arrival − wrap_day(t_arrival − t_gps − (envelope − latency)).

Everything is compared relative to the lock's first d, wrapped to ±12 h, so any offset and the
UTC-of-day wrap at midnight cost nothing.

A clock step (an NTP correction) moves every later d by the step:
- backwards: the new d lies below the envelope by more than the jitter can explain → re-lock at
  once on the new arrivals;
- forwards: fixes arrive later than the jitter allows; they are marked `consistent = False` (the
  chain drops them: their robot time is unknown) and once a short window of them stays above the
  envelope by more than the jitter the tracker re-locks on that window.
A window that slides (its oldest arrivals dropping out) follows any slow drift on its own.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

DAY_S = 86400.0
HALF_DAY_S = DAY_S / 2.0


def wrap_day(dt_s: float) -> float:
    """A time difference wrapped to [−43200, 43200) s (seconds of day wrap at midnight)."""
    return (dt_s + HALF_DAY_S) % DAY_S - HALF_DAY_S


@dataclass(frozen=True, slots=True)
class ClockParams:
    """Windows and thresholds (s); the defaults suit a 5–20 Hz receiver on a serial line."""

    #: The envelope is the minimum over this much arrival time.
    window_s: float = 10.0
    #: A forward step is confirmed when every arrival of this last span stays above the envelope.
    short_window_s: float = 1.0
    #: Settled once the lock spans this long and holds this many arrivals.
    settle_s: float = 3.0
    settle_samples: int = 10
    #: Arrivals departing from the envelope by more than max(step_min_s, step_jitter_factor ×
    #: the jitter seen so far) are a clock step (or a stall), not jitter.
    step_min_s: float = 0.06
    step_jitter_factor: float = 1.5

    def __post_init__(self) -> None:
        for name in ("window_s", "short_window_s", "settle_s", "step_min_s", "step_jitter_factor"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"ClockParams.{name} must be > 0, got {getattr(self, name)!r}")
        if self.short_window_s >= self.window_s:
            raise ValueError("ClockParams.short_window_s must be shorter than window_s")
        if self.settle_samples < 1:
            raise ValueError(f"ClockParams.settle_samples {self.settle_samples!r} must be >= 1")


class ClockTracker:
    """The lower envelope of wrap_day(t_arrival − t_gps), re-locking on a clock step."""

    def __init__(self, params: ClockParams | None = None) -> None:
        self.params = params if params is not None else ClockParams()
        self.reset()

    def reset(self) -> None:
        self._ref = math.nan  # the lock's first d; samples are stored relative to it
        self._lock_t = math.nan  # arrival time the lock began
        self._lock_n = 0
        # (t_arrival, r = wrap(d − ref)) of consistent arrivals, and of the departing ones.
        self._samples: deque[tuple[float, float]] = deque()
        self._departed: deque[tuple[float, float]] = deque()
        self._jitter: deque[float] = deque(maxlen=200)
        self._last_d = math.nan
        #: Re-locks after the first lock (clock steps seen).
        self.relocks = 0

    # --- state --------------------------------------------------------------------------------
    @property
    def locked(self) -> bool:
        return bool(self._samples)

    @property
    def settled(self) -> bool:
        """The envelope is trustworthy: the lock is old enough and has enough arrivals."""
        if not self._samples:
            return False
        p = self.params
        span = self._samples[-1][0] - self._lock_t
        return span >= p.settle_s - 1e-9 and self._lock_n >= p.settle_samples

    @property
    def envelope_s(self) -> float:
        """offset + fixed latency (s, wrapped to ±12 h); NaN before the first arrival."""
        if not self._samples:
            return math.nan
        return wrap_day(self._ref + min(r for _, r in self._samples))

    @property
    def jitter_s(self) -> float:
        """The spread of arrivals above the envelope (a high quantile), for the step threshold."""
        if not self._jitter:
            return 0.0
        ordered = sorted(self._jitter)
        return ordered[min(len(ordered) - 1, int(0.95 * len(ordered)))]

    @property
    def last_excess_s(self) -> float:
        """How far the last arrival lay above the envelope (its jitter) (s); NaN if none."""
        if not self._samples or math.isnan(self._last_d):
            return math.nan
        return wrap_day(self._last_d - self.envelope_s)

    def offset_s(self, latency_s: float) -> float:
        """Robot clock minus GPS time given the fixed latency; NaN until settled."""
        if not self.settled:
            return math.nan
        return wrap_day(self.envelope_s - latency_s)

    # --- arrivals -----------------------------------------------------------------------------
    def observe(self, t_gps_s: float, t_arrival_s: float) -> bool:
        """Record a fix's arrival; False when its time cannot be trusted (a step in progress)."""
        d = wrap_day(t_arrival_s - t_gps_s)
        self._last_d = d
        if not self._samples:
            self._lock(t_arrival_s, d, ())
            return True
        p = self.params
        r = wrap_day(d - self._ref)
        low = min(s for _, s in self._samples)
        threshold = max(p.step_min_s, p.step_jitter_factor * self.jitter_s)
        if r < low - threshold:
            # Earlier than any jitter allows: the clock stepped back (or latency fell).
            self._lock(t_arrival_s, d, ())
            self.relocks += 1
            return True
        if r > low + threshold:
            self._departed.append((t_arrival_s, r))
            while self._departed and self._departed[0][0] < t_arrival_s - p.short_window_s:
                self._departed.popleft()
            # Departed for a whole short window with no consistent arrival since: a step forward.
            newest_ok = self._samples[-1][0]
            first = self._departed[0][0]
            if first > newest_ok and t_arrival_s - newest_ok >= p.short_window_s - 1e-9:
                kept = tuple(self._departed)
                self._lock(kept[0][0], wrap_day(self._ref + kept[0][1]), kept)
                self.relocks += 1
                return True
            return False
        self._departed.clear()
        self._samples.append((t_arrival_s, r))
        self._lock_n += 1
        self._jitter.append(max(0.0, r - low))
        while self._samples and self._samples[0][0] < t_arrival_s - p.window_s:
            self._samples.popleft()
        return True

    def _lock(self, t_s: float, d: float, kept: tuple[tuple[float, float], ...]) -> None:
        """Start a lock at d (arrival time t_s), with already-seen arrivals (relative to the old
        reference) carried over."""
        old_ref = self._ref
        self._ref = d
        self._lock_t = t_s
        self._samples.clear()
        self._departed.clear()
        self._jitter.clear()
        if kept:
            for t, r in kept:
                self._samples.append((t, wrap_day(old_ref + r - d)))
        else:
            self._samples.append((t_s, 0.0))
        low = min(r for _, r in self._samples)
        for _, r in self._samples:
            self._jitter.append(r - low)
        self._lock_n = len(self._samples)

    # --- mapping ------------------------------------------------------------------------------
    def to_robot(self, t_gps_s: float, t_arrival_s: float, latency_s: float = 0.0) -> float:
        """The fix's robot time: t_gps + (envelope − latency), kept within ±12 h of arrival.

        Before the first arrival, the arrival itself minus the latency.
        """
        if not self._samples:
            return t_arrival_s - latency_s
        offset = self.envelope_s - latency_s
        return t_arrival_s - wrap_day(t_arrival_s - t_gps_s - offset)
