"""One mission run as Mission Control sees it: a sans-IO state machine for `altar mcc run`.

The shell sends the route and Set mode 1, then feeds this machine what the robot says — Guidance
and Differential statuses, system errors, a closed connection — each with the time it happened
(any monotonic clock, seconds). The machine says how far the route is done, when it will end,
and how the run ended:

- finished: Guidance bit2 (route active) cleared while the mode is 1, then standstill (measured
  speeds below the thresholds for `standstill_s`) — the contract's "last waypoint reached";
- failsafe: a safety stop (system error 0x08 or Guidance bit3); the cause is the system error
  sent just before 0x08 when there was one (protocol.md);
- restarted: system error 0x09, the runtime restarted (it stands in mode 2; the route is kept);
- link lost: the connection closed, or no Guidance status for `status_timeout_s`;
- interrupted: the mode left 1 without a safety stop (an Abort, a manual drive, another MCC).

Nothing here reads a clock or touches a socket.
"""

from __future__ import annotations

import itertools
import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum

from altar.protocol.codes import (
    NO_SEGMENT,
    GuidanceFlag,
    Mode,
    SystemErrorCode,
    system_error_meaning,
)

#: System error 0x09 (protocol v1.1): the runtime restarted and stands in mode 2.
ROBOT_RESTARTED = 0x09


class Outcome(Enum):
    FINISHED = "finished"
    FAILSAFE = "failsafe"
    RESTARTED = "restarted"
    LINK_LOST = "link lost"
    INTERRUPTED = "interrupted"


@dataclass(frozen=True, slots=True)
class RunParams:
    """Thresholds of one run (SI units)."""

    #: Lengths of the route's segments, in order (segment i runs from waypoint i to i + 1).
    segment_lengths_m: tuple[float, ...]
    #: Standstill: |linear| and |angular| measured speeds below these for standstill_s.
    standstill_mps: float = 0.02
    standstill_radps: float = 0.02
    standstill_s: float = 0.5
    #: No Guidance status for this long (the robot streams it at several Hz): the link is lost.
    status_timeout_s: float = 3.0
    #: After Set mode 1 is accepted, statuses sampled before it may still say mode 2.
    mode_grace_s: float = 1.0
    #: The ETA's speed: metres done over this window, most recent first.
    rate_window_s: float = 30.0

    def __post_init__(self) -> None:
        if not self.segment_lengths_m:
            raise ValueError("a run needs a route of at least one segment (two waypoints)")
        for name in ("standstill_s", "status_timeout_s", "mode_grace_s", "rate_window_s"):
            v = getattr(self, name)
            if not (v > 0 and math.isfinite(v)):
                raise ValueError(f"{name} {v!r} must be > 0 and finite")
        if any(not (x >= 0 and math.isfinite(x)) for x in self.segment_lengths_m):
            raise ValueError("segment lengths must be finite and ≥ 0")

    @property
    def total_m(self) -> float:
        return sum(self.segment_lengths_m)


@dataclass(frozen=True, slots=True)
class Progress:
    """How far the route is: segment (1-based, of `segments`), the fraction of its length done,
    and the estimated seconds left (None until the robot has been seen moving)."""

    segment: int
    segments: int
    fraction: float
    done_m: float
    eta_s: float | None
    cross_track_m: float

    def line(self) -> str:
        """The one-line form `altar mcc run` prints: segment 3/12  41.2 %  ETA 0:04:12."""
        eta = "--:--" if self.eta_s is None else format_duration(self.eta_s)
        return f"segment {self.segment}/{self.segments}  {100.0 * self.fraction:5.1f} %  ETA {eta}"


@dataclass(frozen=True, slots=True)
class Ending:
    """How the run ended: the outcome, the system error that caused it (if any) and a sentence."""

    outcome: Outcome
    t_s: float
    code: int | None
    message: str


def format_duration(seconds: float) -> str:
    s = max(0, round(seconds))
    h, rest = divmod(s, 3600)
    m, s = divmod(rest, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m}:{s:02d}"


def _name(code: int) -> str:
    return f"0x{code:02X} {system_error_meaning(code)}"


class MissionRun:
    """Feed it the robot's statuses and errors; read `progress()` and `ending`."""

    def __init__(self, params: RunParams, started_t_s: float) -> None:
        self.params = params
        self.started_t_s = started_t_s
        self.ending: Ending | None = None
        self._starts_m = [0.0]
        for length in params.segment_lengths_m:
            self._starts_m.append(self._starts_m[-1] + length)
        self._seen_auto = False
        self._arrived_t_s: float | None = None
        self._still_since_s: float | None = None
        self._last_guidance_t_s = started_t_s
        self._last_error: int | None = None
        self._segment = 0
        self._done_m = 0.0
        self._xte_m = 0.0
        self._samples: deque[tuple[float, float]] = deque()
        self._now_s = started_t_s

    # --- inputs ---------------------------------------------------------------------------
    def guidance(
        self,
        t_s: float,
        mode: int,
        flags: int,
        segment_index: int,
        cross_track_m: float,
        distance_to_target_m: float,
    ) -> Ending | None:
        """A Guidance status (the protocol's fields)."""
        if self.ending is not None:
            return self.ending
        self._now_s = max(self._now_s, t_s)
        self._last_guidance_t_s = t_s
        if flags & GuidanceFlag.SAFETY_STOP and (self._seen_auto or mode == Mode.AUTO):
            return self._safety_stop(t_s)
        if mode != Mode.AUTO:
            if self._seen_auto or t_s - self.started_t_s > self.params.mode_grace_s:
                return self._end(
                    Outcome.INTERRUPTED,
                    t_s,
                    None,
                    f"the robot left auto (mode {mode}) before the route was finished: "
                    "aborted, driven by hand, or set by another MCC",
                )
            return None
        self._seen_auto = True
        if segment_index != NO_SEGMENT and 0 <= segment_index < len(self.params.segment_lengths_m):
            self._segment = segment_index
            length = self.params.segment_lengths_m[segment_index]
            along = length - distance_to_target_m if math.isfinite(distance_to_target_m) else 0.0
            done = self._starts_m[segment_index] + min(max(along, 0.0), length)
            # Progress never runs backwards: the lead-in of a join may briefly add distance.
            self._done_m = max(self._done_m, done)
            self._xte_m = cross_track_m if math.isfinite(cross_track_m) else 0.0
        if flags & GuidanceFlag.ROUTE_ACTIVE:
            self._arrived_t_s = None
        elif self._arrived_t_s is None:
            self._arrived_t_s = t_s
            self._segment = len(self.params.segment_lengths_m) - 1
            self._done_m = self.params.total_m
        self._remember(t_s)
        return self._check_finished(t_s)

    def motion(self, t_s: float, linear_mps: float, angular_radps: float) -> Ending | None:
        """Measured speeds (a Differential status)."""
        if self.ending is not None:
            return self.ending
        self._now_s = max(self._now_s, t_s)
        p = self.params
        still = abs(linear_mps) < p.standstill_mps and abs(angular_radps) < p.standstill_radps
        if not still:
            self._still_since_s = None
        elif self._still_since_s is None:
            self._still_since_s = t_s
        return self._check_finished(t_s)

    def system_error(self, t_s: float, code: int) -> Ending | None:
        if self.ending is not None:
            return self.ending
        self._now_s = max(self._now_s, t_s)
        if code == ROBOT_RESTARTED:
            return self._end(
                Outcome.RESTARTED,
                t_s,
                code,
                "the robot restarted (system error 0x09): it stands in mode 2 with the route "
                "kept; run again to resume",
            )
        if code == SystemErrorCode.SAFETY_STOP:
            return self._safety_stop(t_s)
        self._last_error = code
        return None

    def connection_lost(self, t_s: float, reason: str) -> Ending | None:
        if self.ending is not None:
            return self.ending
        return self._end(Outcome.LINK_LOST, t_s, None, f"link to the robot lost: {reason}")

    def tick(self, t_s: float) -> Ending | None:
        """Time passes (call it at least once a second): the silence watchdog."""
        if self.ending is not None:
            return self.ending
        self._now_s = max(self._now_s, t_s)
        silent = t_s - self._last_guidance_t_s
        if silent > self.params.status_timeout_s:
            return self._end(
                Outcome.LINK_LOST,
                t_s,
                None,
                f"link to the robot lost: no Guidance status for {silent:.1f} s",
            )
        return self._check_finished(t_s)

    # --- outputs --------------------------------------------------------------------------
    def progress(self) -> Progress:
        p = self.params
        total = p.total_m
        fraction = 1.0 if total <= 0 else min(1.0, self._done_m / total)
        return Progress(
            self._segment + 1,
            len(p.segment_lengths_m),
            fraction,
            self._done_m,
            self._eta_s(total - self._done_m),
            self._xte_m,
        )

    # --- internals ------------------------------------------------------------------------
    def _remember(self, t_s: float) -> None:
        s = self._samples
        s.append((t_s, self._done_m))
        while len(s) > 2 and t_s - s[1][0] >= self.params.rate_window_s:
            s.popleft()

    def _eta_s(self, remaining_m: float) -> float | None:
        if remaining_m <= 0:
            return 0.0
        if len(self._samples) < 2:
            return None
        (t0, d0), (t1, d1) = self._samples[0], self._samples[-1]
        if t1 - t0 <= 0 or d1 - d0 <= 0:
            return None
        return remaining_m / ((d1 - d0) / (t1 - t0))

    def _check_finished(self, t_s: float) -> Ending | None:
        arrived, still = self._arrived_t_s, self._still_since_s
        if arrived is None or still is None:
            return None
        # Standstill counts from whichever came later: arriving, or the wheels stopping.
        since = max(arrived, still)
        if t_s - since >= self.params.standstill_s:
            return self._end(
                Outcome.FINISHED,
                t_s,
                None,
                f"finished: {len(self.params.segment_lengths_m)} segments, "
                f"{self.params.total_m:.1f} m in {format_duration(t_s - self.started_t_s)}",
            )
        return None

    def _safety_stop(self, t_s: float) -> Ending:
        cause = self._last_error
        if cause is not None:
            text = f"failsafe stop: {_name(cause)}, then 0x08 {system_error_meaning(0x08)}"
        else:
            text = f"failsafe stop: 0x08 {system_error_meaning(0x08)}"
        return self._end(Outcome.FAILSAFE, t_s, SystemErrorCode.SAFETY_STOP, text, cause)

    def _end(
        self, outcome: Outcome, t_s: float, code: int | None, text: str, cause: int | None = None
    ) -> Ending:
        if self.ending is None:
            where = self.progress()
            if outcome is not Outcome.FINISHED:
                text += f" (at segment {where.segment}/{where.segments}, {where.fraction:.1%})"
            self.ending = Ending(outcome, t_s, cause if cause is not None else code, text)
        return self.ending


def segment_lengths(points_m: Sequence[tuple[float, float]]) -> tuple[float, ...]:
    """Lengths of the legs between successive local-frame points."""
    return tuple(
        math.hypot(x1 - x0, y1 - y0) for (x0, y0), (x1, y1) in itertools.pairwise(points_m)
    )
