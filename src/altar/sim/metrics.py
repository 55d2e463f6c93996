"""Metrics of simulation.md, computed from the TRUE trajectory against the route.

Segment membership is geometric and the same for every controller, so switching segments early or
late changes nothing in how a run is scored.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from altar.planning.segments import change_segment_distance, next_angle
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
#: `reached` also needs the final standstill within this along-track distance of the end (m).
REACHED_ALONG_TRACK_M = 0.5


def merged_waypoints(waypoints: Sequence[Point], merge_m: float = MERGE_DISTANCE_M) -> list[Point]:
    out: list[Point] = []
    for p in waypoints:
        if out and math.hypot(p[0] - out[-1][0], p[1] - out[-1][1]) < merge_m:
            continue
        out.append((float(p[0]), float(p[1])))
    return out


@dataclass(frozen=True, slots=True)
class _Line:
    ax: float
    ay: float
    ux: float
    uy: float
    length: float
    direction: float
    change_m: float  # along-track distance left at which the next segment begins (inf: last)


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


@dataclass(slots=True)
class _SegmentScore:
    acquired_at: int | None = None
    side: float = 0.0
    n: int = 0
    sum_sq: float = 0.0
    max_scored: float = 0.0
    max_all: float = 0.0
    overshoot: float = 0.0


@dataclass(slots=True)
class Scoring:
    """Per-sample segment and cross-track error, and the metrics object."""

    segment: list[int] = field(default_factory=list)
    xte: list[float] = field(default_factory=list)
    scored: list[bool] = field(default_factory=list)
    metrics: dict[str, Any] = field(default_factory=dict)


def score(tr: Trajectory, waypoints: Sequence[Point], duration_limit_s: float) -> Scoring:
    """Score a trajectory against the route (waypoints in the local frame, m)."""
    wps = merged_waypoints(waypoints)
    lines = _lines(wps)
    out = Scoring()
    if not lines or len(tr) == 0:
        out.metrics = _empty_metrics()
        return out
    stats = [_SegmentScore() for _ in lines]
    seg = 0
    last = len(lines) - 1
    prev_x, prev_y = tr.x[0], tr.y[0]
    for i in range(len(tr)):
        px, py = tr.x[i], tr.y[i]
        while seg < last:
            ln = lines[seg]
            remaining = ln.length - ((px - ln.ax) * ln.ux + (py - ln.ay) * ln.uy)
            if remaining > ln.change_m:
                break
            seg += 1
        ln = lines[seg]
        e = ln.ux * (py - ln.ay) - ln.uy * (px - ln.ax)
        s = stats[seg]
        ae = abs(e)
        if ae > s.max_all:
            s.max_all = ae
        scored = False
        if s.acquired_at is None:
            if (
                ae <= ACQUIRE_XTE_M
                and math.cos(tr.heading[i] - ln.direction) > 0.0
                and tr.v[i] > ACQUIRE_SPEED_MPS
            ):
                s.acquired_at = i
                before = ln.ux * (prev_y - ln.ay) - ln.uy * (prev_x - ln.ax) if i > 0 else 0.0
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
        out.segment.append(seg)
        out.xte.append(e)
        out.scored.append(scored)
        prev_x, prev_y = px, py
    out.metrics = _metrics(tr, wps, lines, stats, seg, duration_limit_s)
    return out


def _empty_metrics() -> dict[str, Any]:
    return {
        "max_xte_m": None,
        "rms_xte_m": None,
        "max_overshoot_m": None,
        "stop_error_m": None,
        "wheel_reversals": 0,
        "reverse_s": 0.0,
        "route_time_s": None,
        "reached": False,
        "segments": [],
    }


def _metrics(
    tr: Trajectory,
    wps: list[Point],
    lines: list[_Line],
    stats: list[_SegmentScore],
    final_seg: int,
    duration_limit_s: float,
) -> dict[str, Any]:
    n = len(tr)
    # Final standstill: the run of |v| < 0.01 m/s that reaches the end of the log, ≥ 0.5 s long.
    j = n - 1
    while j >= 0 and abs(tr.v[j]) < STANDSTILL_SPEED_MPS:
        j -= 1
    still_start = j + 1
    standstill = still_start < n and tr.t[n - 1] - tr.t[still_start] >= STANDSTILL_S - 1e-9
    first_motion = next((i for i in range(n) if abs(tr.v[i]) > MOTION_SPEED_MPS), None)

    stop_error = route_time = None
    reached = False
    if standstill and first_motion is not None and first_motion < still_start:
        end = wps[-1]
        stop_error = math.hypot(tr.x[-1] - end[0], tr.y[-1] - end[1])
        route_time = tr.t[still_start] - tr.t[first_motion]
        ln = lines[-1]
        remaining = ln.length - ((tr.x[-1] - ln.ax) * ln.ux + (tr.y[-1] - ln.ay) * ln.uy)
        reached = (
            final_seg == len(lines) - 1
            and remaining <= REACHED_ALONG_TRACK_M
            and tr.t[still_start] <= duration_limit_s
        )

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
    for k, s in enumerate(stats):
        acquired = s.acquired_at is not None
        if acquired:
            any_scored = True
            max_xte = max(max_xte, s.max_scored)
            overshoot = max(overshoot, s.overshoot)
            total_sq += s.sum_sq
            total_n += s.n
        elif k <= final_seg:
            max_xte = max(max_xte, s.max_all)
        segments.append(
            {
                "segment": k,
                "acquired": acquired,
                "max_xte_m": s.max_scored if acquired else (s.max_all if k <= final_seg else None),
                "rms_xte_m": math.sqrt(s.sum_sq / s.n) if s.n else None,
                "max_overshoot_m": s.overshoot if acquired else None,
            }
        )
    return {
        "max_xte_m": max_xte,
        "rms_xte_m": math.sqrt(total_sq / total_n) if total_n else None,
        "max_overshoot_m": overshoot if any_scored else None,
        "stop_error_m": stop_error,
        "wheel_reversals": reversals,
        "reverse_s": reverse_s,
        "route_time_s": route_time,
        "reached": reached,
        "segments": segments,
    }
