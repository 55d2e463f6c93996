"""A field plan cut into the fleet's work: headland arcs first, then the rows in blocks.

The single-robot plan (altar.field.plan) stays the one source of geometry. Its route is cut in two:
- the headland passes (everything from the first headland segment on) become one path, split by
  estimated time into N arcs. The team drives them first, as a convoy: every robot starts at the
  beginning of its arc and all move the same way round, so none meets another head-on, and the
  rows' turns later run on worked headland;
- the rows (each one row segment of the route, with the turn before it as its lead-in) are split
  into N blocks of consecutive rows, balanced by the planner's time estimate. Consecutive rows of
  the plan are neighbours in the field, so robots work apart from each other and each block is
  driven with the plan's own turns.
Each row keeps its lane (its offset across the row direction) so the supervisor can keep two
robots off neighbouring rows at the same time.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

from shapely.geometry import LineString, Point, Polygon
from shapely.ops import substring

from altar.field.estimate import segment_times
from altar.field.plan import HEADLAND, ROW, TRANSIT, FieldPlan
from altar.field.rows import math_dir
from altar.vehicle.params import VehicleParams

XY = tuple[float, float]

ROW_TASK = "row"
ARC_TASK = "arc"


@dataclass(frozen=True, slots=True)
class Task:
    """One piece of work: a polyline with a kind per segment (the plan's kinds)."""

    id: int
    kind: str  # ROW_TASK or ARC_TASK
    points: tuple[XY, ...]
    kinds: tuple[str, ...]
    est_s: float
    #: Row tasks: the row's lane (offset across the rows, m) and along-row extent (m).
    lane_m: float = 0.0
    along_m: tuple[float, float] = (0.0, 0.0)
    #: The plan's way into this task: its points from the end of `lead_from` (that end first)
    #: up to this task's start (exclusive), with the kind of each of its len(lead) segments; used
    #: when the robot comes straight from that task's end.
    lead_from: int | None = None
    lead: tuple[XY, ...] = ()
    lead_kinds: tuple[str, ...] = ()

    @property
    def length_m(self) -> float:
        p = self.points
        return sum(math.dist(p[i], p[i + 1]) for i in range(len(p) - 1))


@dataclass(frozen=True, slots=True)
class FleetWork:
    """The work of a field for N robots: arcs (one per robot) and row blocks (one per robot)."""

    arcs: tuple[Task, ...]
    blocks: tuple[tuple[Task, ...], ...]
    row_dir_rad: float
    width_m: float
    #: The outer headland passes as closed loops (outermost first), all turning the same way.
    loops: tuple[LineString, ...] = ()
    #: True when the arcs end on the innermost outer loop (no passes round holes follow).
    arcs_end_on_loop: bool = False

    @property
    def tasks(self) -> tuple[Task, ...]:
        return self.arcs + tuple(t for b in self.blocks for t in b)


def _split_by(weights: Sequence[float], n: int) -> list[int]:
    """Cut points (indices) splitting the weights into n consecutive groups of near-equal sums:
    group k is [cuts[k], cuts[k+1]). Groups may be empty when there are fewer items than n."""
    total = sum(weights)
    cuts = [0]
    acc = 0.0
    k = 1
    for i, w in enumerate(weights):
        # Cut before item i when that lands nearer the k-th share than cutting after it.
        while k < n and acc + w / 2.0 > total * k / n and len(cuts) <= k:
            cuts.append(i)
            k += 1
        acc += w
    while len(cuts) < n:
        cuts.append(len(weights))
    cuts.append(len(weights))
    return cuts


def _clean_cuts(rows: Sequence[Task]) -> list[bool]:
    """clean[i]: cutting before row i leaves the rows of its cell on either side of the cut on
    either side of each other across the field (a skip pattern's blocks interleave rows; a cut
    inside one would put two robots on neighbouring rows)."""
    n = len(rows)
    cell = [0] * n
    for i in range(1, n):
        joined = rows[i].lead_from == rows[i - 1].id and TRANSIT not in rows[i].lead_kinds
        cell[i] = cell[i - 1] if joined else cell[i - 1] + 1
    clean = [True] * (n + 1)
    for i in range(1, n):
        if cell[i] != cell[i - 1]:
            continue
        c = cell[i]
        before = [r.lane_m for j, r in enumerate(rows[:i]) if cell[j] == c]
        after = [r.lane_m for j, r in enumerate(rows[i:], start=i) if cell[j] == c]
        clean[i] = max(before) < min(after) or min(before) > max(after)
    return clean


def _split_clean(rows: Sequence[Task], n: int) -> list[int]:
    """Cut points as _split_by, each moved to the nearest clean cut (by cumulative time)."""
    weights = [t.est_s for t in rows]
    ideal = _split_by(weights, n)
    clean = _clean_cuts(rows)
    cum = [0.0]
    for w in weights:
        cum.append(cum[-1] + w)
    out = [0]
    for k in range(1, n):
        target = cum[ideal[k]]
        lo = out[-1]
        cands = [i for i in range(lo, len(rows) + 1) if clean[i]]
        best = min(cands, key=lambda i: (abs(cum[i] - target), i)) if cands else len(rows)
        out.append(max(best, lo))
    out.append(len(rows))
    return out


def _cut_path(
    points: Sequence[XY], kinds: Sequence[str], times: Sequence[float], n: int
) -> list[tuple[list[XY], list[str], float]]:
    """The polyline cut into n consecutive pieces of near-equal time. A cut falls inside a
    segment, or on its nearer end when it would leave less than 0.5 m of it."""
    cum = [0.0]
    for t in times:
        cum.append(cum[-1] + t)
    total = cum[-1]
    # Each cut: (segment, fraction along it), in order.
    cuts: list[tuple[int, float]] = []
    for k in range(1, n):
        target = total * k / n
        i = next((j for j in range(len(times)) if cum[j + 1] >= target), len(times) - 1)
        f = (target - cum[i]) / times[i] if times[i] > 0 else 0.0
        length = math.dist(points[i], points[i + 1])
        if f * length < 0.5:
            f = 0.0
        elif (1.0 - f) * length < 0.5:
            f = 1.0
        if not cuts or (i, f) > cuts[-1]:
            cuts.append((i, f))
    pieces: list[tuple[list[XY], list[str], float]] = []
    cur: list[XY] = [points[0]]
    cur_k: list[str] = []
    t_start = 0.0
    c = 0
    for i in range(len(points) - 1):
        a, b = points[i], points[i + 1]
        while c < len(cuts) and cuts[c][0] == i:
            f = cuts[c][1]
            p = (a[0] + (b[0] - a[0]) * f, a[1] + (b[1] - a[1]) * f)
            if f > 0.0:
                cur.append(p)
                cur_k.append(kinds[i])
            t_cut = cum[i] + f * times[i]
            if len(cur) >= 2:
                pieces.append((cur, cur_k, t_cut - t_start))
                cur, cur_k, t_start = [p], [], t_cut
            c += 1
        if math.dist(cur[-1], b) > 1e-9:
            cur.append(b)
            cur_k.append(kinds[i])
    if len(cur) >= 2:
        pieces.append((cur, cur_k, total - t_start))
    return pieces


def _loops(plan: FieldPlan) -> list[LineString]:
    """The headland passes of the route as closed loops (each run of headland segments without
    its run-on past the start), outer passes first (largest first), then those round holes;
    all turning the way the first one does."""
    wps, kinds = plan.waypoints, plan.kinds
    runs: list[list[XY]] = []
    for i, k in enumerate(kinds):
        if k != HEADLAND:
            continue
        if runs and runs[-1][-1] == wps[i]:
            runs[-1].append(wps[i + 1])
        else:
            runs.append([wps[i], wps[i + 1]])
    loops: list[LineString] = []
    for r in runs:
        # The run closes where it comes back to its first point; what follows is the run-on.
        start = Point(r[0])
        acc = 0.0
        closed = None
        for j in range(1, len(r)):
            seg = LineString([r[j - 1], r[j]])
            if acc > 3.0 and seg.distance(start) < 1e-3:
                closed = acc + seg.project(start)
                break
            acc += seg.length
        line = LineString(r)
        loop = substring(line, 0.0, closed if closed is not None else line.length)
        if isinstance(loop, LineString) and loop.length > 1.0:
            loops.append(loop)
    if not loops:
        return []
    half = plan.field.area / 2.0

    def area(ln: LineString) -> float:
        return Polygon(ln.coords).area if len(ln.coords) >= 3 else 0.0

    outer = sorted((ln for ln in loops if area(ln) > half), key=area, reverse=True)
    holes = [ln for ln in loops if area(ln) <= half]
    ordered = outer + holes
    sense = Polygon(ordered[0].coords).exterior.is_ccw if area(ordered[0]) > 0 else True
    out = []
    for ln in ordered:
        ccw = Polygon(ln.coords).exterior.is_ccw if area(ln) > 0 else sense
        out.append(ln if ccw == sense else LineString(list(ln.coords)[::-1]))
    return out


def _loop_piece(loop: LineString, a: float, b: float) -> list[XY]:
    """The loop from arc length a to b (b > a; wraps round past the loop's end)."""
    c = loop.length
    pos, remaining = a % c, b - a
    pts: list[XY] = []
    while remaining > 1e-6:
        e = min(c, pos + remaining)
        for x, y, *_ in substring(loop, pos, e).coords:
            q = (float(x), float(y))
            if not pts or math.dist(pts[-1], q) > 0.05:
                pts.append(q)
        remaining -= e - pos
        pos = 0.0
    return pts


def _ring_arcs(
    plan: FieldPlan, n: int, first_id: int, vehicle: VehicleParams, speed_scale: float
) -> list[Task]:
    """One task per robot over all headland passes: robot k works 1/n of every outer pass, the
    passes' cut points one share further round on each pass inwards (so robot k steps in where it
    finished, a lane change `shift` long), then 1/n of each hole's pass."""
    loops = _loops(plan)
    if not loops:
        return []
    half = plan.field.area / 2.0
    outer = [ln for ln in loops if len(ln.coords) >= 3 and Polygon(ln.coords).area > half]
    holes = loops[len(outer) :]
    shift = 4.0 + plan.width_m
    overlap = plan.width_m / 2.0
    paths: list[list[XY]] = [[] for _ in range(n)]
    if outer:
        c0 = outer[0].length
        cut0 = [outer[0].interpolate(c0 * k / n) for k in range(n)]
        for p, loop in enumerate(outer):
            c = loop.length
            cuts = [(loop.project(q) + p * shift) % c for q in cut0]
            for k in range(n):
                a = cuts[(k + p) % n]
                b = cuts[(k + p + 1) % n]
                if b <= a + 1e-6:
                    b += c
                if n == 1:
                    b = a + c
                paths[k] += _loop_piece(loop, a, b + overlap)
    for loop in holes:
        c = loop.length
        for k in range(n):
            paths[k] += _loop_piece(loop, c * k / n, c * (k + 1) / n + overlap)
    out: list[Task] = []
    for k, pts in enumerate(paths):
        clean: list[XY] = []
        for q in pts:
            if not clean or math.dist(clean[-1], q) > 0.15:
                clean.append(q)
        if len(clean) < 2:
            continue
        # Between passes the robot steps across: those legs are transits, not work.
        kinds: list[str] = []
        for qa, qb in itertools.pairwise(clean):
            mid = Point((qa[0] + qb[0]) / 2, (qa[1] + qb[1]) / 2)
            on = any(ln.distance(mid) < 0.05 for ln in loops)
            kinds.append(HEADLAND if on else TRANSIT)
        est = sum(segment_times(clean, kinds, vehicle, speed_scale))
        out.append(Task(first_id + k, ARC_TASK, tuple(clean), tuple(kinds), est))
    return out


def split_work(
    plan: FieldPlan, n: int, vehicle: VehicleParams, speed_scale: float = 1.0
) -> FleetWork:
    """Cut the plan into N headland arcs and N row blocks, each balanced by estimated time."""
    if n < 1:
        raise ValueError(f"a fleet needs at least one robot, got {n}")
    wps, kinds = plan.waypoints, plan.kinds
    times = segment_times(wps, kinds, vehicle, speed_scale)
    phi = math_dir(plan.angle_deg)
    c, s = math.cos(phi), math.sin(phi)
    rows = [i for i, k in enumerate(kinds) if k == ROW]
    first_headland = next((i for i, k in enumerate(kinds) if k == HEADLAND), len(kinds))
    row_tasks: list[Task] = []
    prev_end: int | None = None
    for i in rows:
        if i >= first_headland:
            break
        a, b = wps[i], wps[i + 1]
        lane = -s * (a[0] + b[0]) / 2.0 + c * (a[1] + b[1]) / 2.0
        xa, xb = c * a[0] + s * a[1], c * b[0] + s * b[1]
        lead: tuple[XY, ...] = ()
        lead_k: tuple[str, ...] = ()
        lead_t = 0.0
        lead_from = None
        if prev_end is not None:
            lead = tuple(wps[prev_end + 1 : i])
            lead_k = tuple(kinds[prev_end + 1 : i])
            lead_t = sum(times[prev_end + 1 : i])
            lead_from = len(row_tasks) - 1
        row_tasks.append(
            Task(
                id=len(row_tasks),
                kind=ROW_TASK,
                points=(a, b),
                kinds=(ROW,),
                est_s=times[i] + lead_t,
                lane_m=lane,
                along_m=(min(xa, xb), max(xa, xb)),
                lead_from=lead_from,
                lead=lead,
                lead_kinds=lead_k,
            )
        )
        prev_end = i
    cuts = _split_clean(row_tasks, n)
    blocks = tuple(tuple(row_tasks[cuts[k] : cuts[k + 1]]) for k in range(n))
    arcs = _ring_arcs(plan, n, len(row_tasks), vehicle, speed_scale)
    loops = _loops(plan)
    half = plan.field.area / 2.0
    outer = tuple(ln for ln in loops if len(ln.coords) >= 3 and Polygon(ln.coords).area > half)
    return FleetWork(
        tuple(arcs), blocks, phi, plan.width_m, outer, bool(outer) and len(outer) == len(loops)
    )


__all__ = ["ARC_TASK", "ROW_TASK", "FleetWork", "Task", "split_work"]
