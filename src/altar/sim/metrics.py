"""Metrics of simulation.md (versions 1 and 2), computed from the TRUE trajectory against the route.

Segment membership is geometric and the same for every controller, so switching segments early or
late changes nothing in how a run is scored.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from altar.planning.segments import change_segment_distance, next_angle
from altar.sim.scenario import DEFAULT_ORIGIN, Scenario
from altar.sim.trajectory import Trajectory

Point = tuple[float, float]

#: Scoring constants of simulation.md.
ACQUIRE_XTE_M = 0.055
ACQUIRE_SPEED_MPS = 0.05
SCORING_RADIUS_M = 1.02
MERGE_DISTANCE_M = 0.1
STANDSTILL_SPEED_MPS = 0.01
STANDSTILL_S = 0.5
MOTION_SPEED_MPS = 0.01
REVERSAL_WHEEL_MPS = 0.005
REVERSE_SPEED_MPS = 0.01
#: Version 2: samples this far along the segment past acquisition are "settled" (m).
SETTLED_AFTER_M = 2.0
#: `reached` also needs the final standstill within this along-track distance of the end (m).
REACHED_ALONG_TRACK_M = 0.5
#: The log's mode column: auto.
MODE_AUTO = 1
#: Floating-point slack for the contract's ≥ comparisons (time and along-track distance).
_EPS = 1e-9


def merged_waypoints(waypoints: Sequence[Point], merge_m: float = MERGE_DISTANCE_M) -> list[Point]:
    return _merge(waypoints, merge_m)[0]


def _merge(waypoints: Sequence[Point], merge_m: float) -> tuple[list[Point], list[int]]:
    """The merged waypoints, and for each given waypoint the index it was merged into."""
    out: list[Point] = []
    index: list[int] = []
    for p in waypoints:
        if not (out and math.hypot(p[0] - out[-1][0], p[1] - out[-1][1]) < merge_m):
            out.append((float(p[0]), float(p[1])))
        index.append(len(out) - 1)
    return out, index


@dataclass(frozen=True, slots=True)
class _Line:
    ax: float
    ay: float
    ux: float
    uy: float
    length: float
    direction: float
    change_m: float  # along-track distance left at which the next segment begins (inf: last)

    def along(self, x: float, y: float) -> float:
        """Along-track position s: the projection from the segment's start (m)."""
        return (x - self.ax) * self.ux + (y - self.ay) * self.uy

    def cross(self, x: float, y: float) -> float:
        """Cross-track error, left of the direction of travel positive (m)."""
        return self.ux * (y - self.ay) - self.uy * (x - self.ax)


def _lines(wps: list[Point]) -> list[_Line]:
    lines = []
    for i in range(len(wps) - 1):
        (ax, ay), (bx, by) = wps[i], wps[i + 1]
        length = math.hypot(bx - ax, by - ay)
        if i + 2 < len(wps):
            change = change_segment_distance(
                next_angle(wps[i], wps[i + 1], wps[i + 2]), length, SCORING_RADIUS_M
            )
        else:
            change = -math.inf
        ux, uy = (bx - ax) / length, (by - ay) / length
        lines.append(_Line(ax, ay, ux, uy, length, math.atan2(uy, ux), change))
    return lines


def _heading_along(ln: _Line, heading_rad: float) -> bool:
    """Heading within 90° of the segment's direction (the contract's acquisition test)."""
    return math.cos(heading_rad - ln.direction) > 0.0


def _turns_onto(ln: _Line, tr: Trajectory, i: int) -> bool:
    """Whether the vehicle, heading against ln at sample i, turns onto it (heads along it)
    before it has travelled the leg, its change distance and 5 m more: a leg after a hairpin
    is driven after the row before it; a short spike back in a route that the vehicle drives
    past is not, and must not hold it."""
    reach = ln.length + max(ln.change_m, 0.0) + 5.0
    travelled = 0.0
    for j in range(i + 1, len(tr)):
        travelled += math.hypot(tr.x[j] - tr.x[j - 1], tr.y[j] - tr.y[j - 1])
        if travelled > reach:
            return False
        if _heading_along(ln, tr.heading[j]):
            return True
    return False


@dataclass(slots=True)
class _SegmentScore:
    entered: bool = False
    started: bool = False
    first_s: float = 0.0
    acquired_at: int | None = None
    acquired_s: float = 0.0
    side: float = 0.0
    n: int = 0
    sum_sq: float = 0.0
    max_scored: float = 0.0
    max_all: float = 0.0
    overshoot: float = 0.0
    settled_n: int = 0
    settled_sum_sq: float = 0.0
    settled_max: float = 0.0


@dataclass(slots=True)
class Scoring:
    """Per-sample segment and cross-track error, and the metrics object."""

    segment: list[int] = field(default_factory=list)
    xte: list[float] = field(default_factory=list)
    scored: list[bool] = field(default_factory=list)
    metrics: dict[str, Any] = field(default_factory=dict)


def score(
    tr: Trajectory,
    waypoints: Sequence[Point],
    duration_limit_s: float,
    *,
    origin: tuple[float, float] = DEFAULT_ORIGIN,
    safety_stop: bool | None = None,
    start_segment: int = 0,
) -> Scoring:
    """Score a trajectory against the route (waypoints in the local frame, m).

    `origin` (lat, lon) is the frame the log is written in (reported as `origin`; the default is
    the frame of a scenario that names none). `safety_stop` is the run's own verdict (altar sim
    knows its stop reason); None derives it from the log's mode column (`log_safety_stop`).
    `start_segment` (a resume mid-route) puts the first sample in that segment of the given
    waypoints; the segments before it are not part of the run and are not reported.
    """
    wps, merged_index = _merge(waypoints, MERGE_DISTANCE_M)
    lines = _lines(wps)
    out = Scoring()
    stop = log_safety_stop(tr) if safety_stop is None else safety_stop
    if not lines or len(tr) == 0:
        out.metrics = _empty_metrics(origin, stop, tr, duration_limit_s)
        return out
    first = min(merged_index[min(max(start_segment, 0), len(merged_index) - 1)], len(lines) - 1)
    stats = {k: _SegmentScore() for k in range(first, len(lines))}
    seg = first
    last = len(lines) - 1
    prev_x, prev_y = tr.x[0], tr.y[0]
    decided: dict[int, bool] = {}  # segment -> held until the vehicle turns onto it
    for i in range(len(tr)):
        px, py = tr.x[i], tr.y[i]
        while seg < last:
            ln = lines[seg]
            if ln.length - ln.along(px, py) > ln.change_m:
                break
            # A segment the vehicle heads against and then turns onto is not handed over yet:
            # a short leg after a hairpin is within its change distance already from the long
            # row before it, and the leg after it would be scored from there
            # (docs/simulation.md). Decided once per segment, the first time it would hand over.
            against = not _heading_along(ln, tr.heading[i])
            if against and seg not in decided:
                decided[seg] = _turns_onto(ln, tr, i)
            if against and decided.get(seg, False):
                break
            seg += 1
        ln = lines[seg]
        e = ln.cross(px, py)
        along = ln.along(px, py)
        s = stats[seg]
        along_it = _heading_along(ln, tr.heading[i])
        if not s.started and (along_it or seg == first):
            # The join is measured from where the vehicle turned onto a segment handed over
            # to, and on the run's first segment from where it starts (as the contract does).
            s.started = True
            s.first_s = along
        # Entered once the vehicle heads along it: one left in that same sample is skipped.
        s.entered = s.entered or along_it
        ae = abs(e)
        if ae > s.max_all:
            s.max_all = ae
        scored = False
        if s.acquired_at is None:
            if ae <= ACQUIRE_XTE_M and along_it and tr.v[i] > ACQUIRE_SPEED_MPS:
                s.acquired_at = i
                s.acquired_s = along
                before = ln.cross(prev_x, prev_y) if i > 0 else 0.0
                s.side = 0.0 if before == 0.0 else math.copysign(1.0, before)
                scored = True
        else:
            scored = True
        if scored:
            s.n += 1
            s.sum_sq += e * e
            if ae > s.max_scored:
                s.max_scored = ae
            if s.side != 0.0:
                s.overshoot = max(s.overshoot, -s.side * e)
            if along >= s.acquired_s + SETTLED_AFTER_M - _EPS:
                s.settled_n += 1
                s.settled_sum_sq += e * e
                if ae > s.settled_max:
                    s.settled_max = ae
        out.segment.append(seg)
        out.xte.append(e)
        out.scored.append(scored)
        prev_x, prev_y = px, py
    out.metrics = _metrics(tr, wps, lines, stats, seg, duration_limit_s, origin, stop)
    return out


#: A segment entry's figures (null in a skipped segment's).
_SEGMENT_FIGURES = (
    "max_xte_m",
    "rms_xte_m",
    "max_overshoot_m",
    "acquire_m",
    "settled_max_xte_m",
    "settled_rms_xte_m",
)


def score_scenario(tr: Trajectory, scenario: Scenario, safety_stop: bool | None = None) -> Scoring:
    """`score` with the route, duration limit, origin and start segment of a scenario."""
    return score(
        tr,
        scenario.waypoints,
        scenario.duration_limit_s,
        origin=scenario.origin,
        safety_stop=safety_stop,
        start_segment=scenario.start_segment,
    )


def log_safety_stop(tr: Trajectory) -> bool:
    """A failsafe stopped the run, as the log shows it: the mode column leaves auto (1) while the
    controller still follows a segment (the row before has segment ≥ 0; once the route is
    finished the segment column is −1). An operator's switch out of auto mid-route looks the
    same in a log and counts too."""
    return any(
        tr.mode[i - 1] == MODE_AUTO and tr.mode[i] != MODE_AUTO and tr.segment[i - 1] >= 0
        for i in range(1, len(tr))
    )


def _origin(origin: tuple[float, float]) -> dict[str, float]:
    return {"lat": float(origin[0]), "lon": float(origin[1])}


def _duration_limited(tr: Trajectory, duration_limit_s: float, ended_itself: bool) -> bool:
    """The duration limit ended the run: the log reaches it, and the run had not ended by
    itself (finished or stopped by a failsafe, then the final standstill)."""
    return len(tr) > 0 and tr.t[-1] >= duration_limit_s - _EPS and not ended_itself


def _empty_metrics(
    origin: tuple[float, float], safety_stop: bool, tr: Trajectory, duration_limit_s: float
) -> dict[str, Any]:
    return {
        "max_xte_m": None,
        "rms_xte_m": None,
        "max_overshoot_m": None,
        "stop_error_m": None,
        "wheel_reversals": 0,
        "reverse_s": 0.0,
        "route_time_s": None,
        "reached": False,
        "acquire_m": None,
        "settled_max_xte_m": None,
        "settled_rms_xte_m": None,
        "safety_stop": safety_stop,
        "duration_limited": _duration_limited(tr, duration_limit_s, False),
        "origin": _origin(origin),
        "segments": [],
    }


def _metrics(
    tr: Trajectory,
    wps: list[Point],
    lines: list[_Line],
    stats: dict[int, _SegmentScore],
    final_seg: int,
    duration_limit_s: float,
    origin: tuple[float, float],
    safety_stop: bool,
) -> dict[str, Any]:
    n = len(tr)
    # Final standstill: the run of |v| < 0.01 m/s that reaches the end of the log, ≥ 0.5 s long.
    j = n - 1
    while j >= 0 and abs(tr.v[j]) < STANDSTILL_SPEED_MPS:
        j -= 1
    still_start = j + 1
    standstill = still_start < n and tr.t[n - 1] - tr.t[still_start] >= STANDSTILL_S - _EPS
    first_motion = next((i for i in range(n) if abs(tr.v[i]) > MOTION_SPEED_MPS), None)

    stop_error = route_time = None
    reached = complete = False
    if standstill and first_motion is not None and first_motion < still_start:
        end = wps[-1]
        stop_error = math.hypot(tr.x[-1] - end[0], tr.y[-1] - end[1])
        route_time = tr.t[still_start] - tr.t[first_motion]
        ln = lines[-1]
        remaining = ln.length - ln.along(tr.x[-1], tr.y[-1])
        complete = final_seg == len(lines) - 1 and remaining <= REACHED_ALONG_TRACK_M
        reached = complete and tr.t[still_start] <= duration_limit_s
    limited = _duration_limited(tr, duration_limit_s, standstill and (complete or safety_stop))

    reversals = 0
    in_reversal = False
    reverse_s = 0.0
    for i in range(n):
        vl, vr = tr.v_left[i], tr.v_right[i]
        rev = vl * vr < 0.0 and abs(vl) > REVERSAL_WHEEL_MPS and abs(vr) > REVERSAL_WHEEL_MPS
        if rev and not in_reversal:
            reversals += 1
        in_reversal = rev
        if i > 0 and tr.v[i] < -REVERSE_SPEED_MPS:
            reverse_s += tr.t[i] - tr.t[i - 1]

    segments = []
    max_xte = 0.0
    total_sq = 0.0
    total_n = 0
    overshoot = 0.0
    any_scored = False
    all_acquired = True
    acquire: float = 0.0
    settled_sq = 0.0
    settled_n = 0
    settled_max = 0.0
    for k, s in stats.items():
        acquired = s.acquired_at is not None
        acquire_m = max(0.0, s.acquired_s - s.first_s) if acquired else None
        # Passed over by the membership rule (a short leg between two sharp turns, turned
        # onto already within its own change distance): no sample heading along it is in it.
        # Not scorable, so not a failure either (docs/simulation.md).
        skipped = not s.entered and k < final_seg
        if skipped:
            segments.append(
                {
                    "segment": k,
                    "acquired": None,
                    "skipped": True,
                    **dict.fromkeys(_SEGMENT_FIGURES),
                }
            )
            continue
        if acquired:
            any_scored = True
            max_xte = max(max_xte, s.max_scored)
            overshoot = max(overshoot, s.overshoot)
            total_sq += s.sum_sq
            total_n += s.n
            acquire = max(acquire, s.acquired_s - s.first_s)
            settled_sq += s.settled_sum_sq
            settled_n += s.settled_n
            settled_max = max(settled_max, s.settled_max)
        else:
            all_acquired = False
            if k <= final_seg:
                max_xte = max(max_xte, s.max_all)
        segments.append(
            {
                "segment": k,
                "acquired": acquired,
                "max_xte_m": s.max_scored if acquired else (s.max_all if k <= final_seg else None),
                "rms_xte_m": math.sqrt(s.sum_sq / s.n) if s.n else None,
                "max_overshoot_m": s.overshoot if acquired else None,
                "acquire_m": acquire_m,
                "settled_max_xte_m": s.settled_max if s.settled_n else None,
                "settled_rms_xte_m": (
                    math.sqrt(s.settled_sum_sq / s.settled_n) if s.settled_n else None
                ),
            }
        )
    # A segment never acquired is a failure: the run's join and settled figures are null (a
    # study ranks null as +∞) rather than the figures of the segments that went well.
    settled = all_acquired and settled_n > 0
    return {
        "max_xte_m": max_xte,
        "rms_xte_m": math.sqrt(total_sq / total_n) if total_n else None,
        "max_overshoot_m": overshoot if any_scored else None,
        "stop_error_m": stop_error,
        "wheel_reversals": reversals,
        "reverse_s": reverse_s,
        "route_time_s": route_time,
        "reached": reached,
        "acquire_m": max(0.0, acquire) if all_acquired else None,
        "settled_max_xte_m": settled_max if settled else None,
        "settled_rms_xte_m": math.sqrt(settled_sq / settled_n) if settled else None,
        "safety_stop": safety_stop,
        "duration_limited": limited,
        "origin": _origin(origin),
        "segments": segments,
    }
