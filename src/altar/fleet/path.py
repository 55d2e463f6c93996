"""One robot's path through its work: waypoints with a kind and an optional row lane per segment,
its hold points, and where along it the robot is.

Hold points are where a robot may be told to wait: points on rows and headland passes at least
`hold_clear_m` from the segment's ends, every `piece_m`, the convoy's approach on the worked
innermost pass, and the path's end. No hold point lies on a headland turn or a transit, so
whatever is granted covers a whole turn or transit, and a waiting robot stands on a row or a
pass, away from the headland where the others turn and off the rows others work.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from altar.field.plan import WORKING_KINDS

#: Segment kinds with hold points inside: rows and headland passes. Never turns, nor transits: a
#: transit crosses other robots' rows, so it is granted whole, with the row it leads to.
HOLD_KINDS = WORKING_KINDS

XY = tuple[float, float]
Lane = tuple[float, float, float]  # lane offset, along-row min, along-row max (m)


def advance_along(
    pos: XY, route: list[XY], cursor: int, distance_m: float
) -> tuple[XY, int, float]:
    """Move from pos towards route[cursor], then on through the route, by distance_m (an ideal
    robot following its waypoints exactly): (new position, new cursor, distance moved)."""
    left, moved = distance_m, 0.0
    while left > 1e-12 and cursor < len(route):
        tx, ty = route[cursor]
        d = math.dist(pos, (tx, ty))
        if d <= left:
            pos, left, moved = (tx, ty), left - d, moved + d
            cursor += 1
        else:
            f = left / d
            pos = (pos[0] + (tx - pos[0]) * f, pos[1] + (ty - pos[1]) * f)
            moved, left = moved + left, 0.0
    return pos, cursor, moved


@dataclass(slots=True)
class RobotPath:
    points: list[XY] = field(default_factory=list)
    kinds: list[str] = field(default_factory=list)
    lanes: list[Lane | None] = field(default_factory=list)
    #: Task id of each segment (-1: a connection between tasks).
    task: list[int] = field(default_factory=list)
    #: Phase of each segment: 0 the headland convoy, 1 the rows (connections: the next task's).
    phase: list[int] = field(default_factory=list)
    holdable: list[bool] = field(default_factory=list)
    cum: list[float] = field(default_factory=list)

    def start(self, p: XY) -> None:
        self.points = [p]
        self.kinds, self.lanes, self.task, self.phase = [], [], [], []
        self.holdable = [True]
        self.cum = [0.0]

    @property
    def end(self) -> XY:
        return self.points[-1]

    def add(self, p: XY, kind: str, lane: Lane | None, task: int, phase: int = 0) -> None:
        """Append a point; a point closer than MIN_GAP_M to the last one is dropped (the route
        merges waypoints below 0.1 m)."""
        if math.dist(p, self.points[-1]) < MIN_GAP_M:
            return
        self.cum.append(self.cum[-1] + math.dist(p, self.points[-1]))
        self.points.append((float(p[0]), float(p[1])))
        self.kinds.append(kind)
        self.lanes.append(lane)
        self.task.append(task)
        self.phase.append(phase)
        self.holdable.append(False)

    def add_densified(
        self,
        p: XY,
        kind: str,
        lane: Lane | None,
        task: int,
        piece_m: float,
        clear_m: float,
        phase: int = 0,
    ) -> None:
        """Append a segment, with hold points inside it when it is a working one."""
        a = self.end
        length = math.dist(a, p)
        if kind in HOLD_KINDS and length > 2.0 * clear_m:
            n = max(1, math.floor((length - 2.0 * clear_m) / piece_m))
            for j in range(n + 1):
                s = clear_m + (length - 2.0 * clear_m) * (j / n)
                q = (a[0] + (p[0] - a[0]) * s / length, a[1] + (p[1] - a[1]) * s / length)
                self.add(q, kind, lane, task, phase)
                self.holdable[-1] = True
        self.add(p, kind, lane, task, phase)

    def truncate(self, n_points: int) -> None:
        """Keep the first n_points points."""
        del self.points[n_points:]
        del self.cum[n_points:]
        del self.holdable[n_points:]
        del self.kinds[n_points - 1 :]
        del self.lanes[n_points - 1 :]
        del self.task[n_points - 1 :]
        del self.phase[n_points - 1 :]

    def finish(self) -> None:
        """The end is a hold point (where the robot stops when its work is done)."""
        self.holdable[-1] = True

    def project(self, p: XY, seg_hint: int, upto: int | None = None) -> tuple[int, float]:
        """(segment, arc length) of the point's projection, searching from the hint on to segment
        `upto` (default: a few on): progress only moves forwards."""
        best = (math.inf, seg_hint, self.cum[min(seg_hint, len(self.cum) - 1)])
        last = len(self.points) - 2
        end = seg_hint + 4 if upto is None else max(upto, seg_hint)
        for k in range(max(0, seg_hint), min(last, end) + 1):
            a, b = self.points[k], self.points[k + 1]
            f, d = segment_projection(a, b, p)
            if d < best[0] - 1e-9:
                best = (d, k, self.cum[k] + f * math.sqrt((b[0] - a[0]) ** 2 + (b[1] - a[1]) ** 2))
        return best[1], best[2]

    def point_at(self, seg: int, s: float) -> XY:
        a, b = self.points[seg], self.points[min(seg + 1, len(self.points) - 1)]
        length = self.cum[min(seg + 1, len(self.cum) - 1)] - self.cum[seg]
        f = 0.0 if length <= 0 else max(0.0, min(1.0, (s - self.cum[seg]) / length))
        return (a[0] + (b[0] - a[0]) * f, a[1] + (b[1] - a[1]) * f)


def segment_projection(a: XY, b: XY, q: XY) -> tuple[float, float]:
    """Where q projects onto the segment a–b (0 at a, 1 at b, clamped) and its distance from it."""
    dx, dy = b[0] - a[0], b[1] - a[1]
    ll = dx * dx + dy * dy
    f = 0.0 if ll <= 0 else max(0.0, min(1.0, ((q[0] - a[0]) * dx + (q[1] - a[1]) * dy) / ll))
    return f, math.hypot(a[0] + f * dx - q[0], a[1] + f * dy - q[1])


#: Smallest gap kept between consecutive waypoints (m), above the route's 0.1 m merge distance.
MIN_GAP_M = 0.15

__all__ = ["MIN_GAP_M", "Lane", "RobotPath"]
