"""The fleet supervisor: sans-IO, given the plan, the robots' states and the time, it answers with
per-robot commands. The same object runs in `altar fleet sim` and would run over the network.

How robots are kept apart (a multi-AGV traffic manager's zone reservation, on paths):
- Each robot is granted its path piece by piece; a piece ends at a hold point (path.py). Its
  *claim* is the path from where it is to the end of what it was granted: it is somewhere on it
  until it is granted more, and it stops at its end.
- A piece is granted only if the claim it makes stays `min_separation_m + 2 · margin_m` from
  every other robot's claim (margin_m covers tracking error and the corners' arcs cutting inside
  the polyline), and no row in it is a neighbour (lanes less than 1.5 widths apart, overlapping
  along the rows) of a row in another robot's claim: adjacent robots never work adjacent rows at
  the same time. So centre-to-centre distance never falls below min_separation_m, whatever the
  speeds, as long as each robot tracks within the margin.
- A robot whose next piece is refused waits at its hold point (its route simply ends there).
  Grants are made `lookahead_m` ahead, so a robot that is not refused never slows down.
- A robot stopped for good (down) keeps its spot as a claim. Its remaining work goes to the
  others (split by time, nearest first); a robot held `stall_s` by claims that do not move
  (robots down, finished or themselves held) detours around them, dropping the part of its
  path they block.
- abort() stops every robot (the operator's Abort): nothing more is granted.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import shapely
from shapely.geometry import LineString, Point, Polygon
from shapely.geometry.base import BaseGeometry

from altar.field.plan import FieldPlan
from altar.field.space import TRANSIT, RouteBuilder, TransitSpace, cell_transit
from altar.field.turns import TurnNeeds, corner_fits, turn_needs
from altar.fleet.path import RobotPath, segment_projection
from altar.fleet.work import ARC_TASK, ROW_TASK, FleetWork, Task, _split_by, split_work
from altar.planning.segments import turn_angle
from altar.vehicle.params import VehicleParams

XY = tuple[float, float]
#: A robot's claim: its path (or spot), the discs round corners it may drive wide (or None), and
#: the lanes (offset, along-row extent) of the rows in it.
Claim = tuple[BaseGeometry | None, BaseGeometry | None, list[tuple[float, float, float]]]

#: A transit corner the corner planner cannot drive may be driven wide, up to this far from its
#: vertex (m): the default law's join swings out where a corner has too little room (a 3.7 m
#: excursion was seen at a 135° transit corner with a 2.2 m leg after it).
SHARP_CORNER_REACH_M = 4.5
#: Sides of the polygon a transit keeps out of round a robot that will not move: 22.5° corners
#: with 1.4 m legs at the default clearance, all drivable; its corners (0.07 m further out than
#: its sides) lie inside the cut round the robot (CUT_EXTRA_M).
KEEP_OUT_SIDES = 16
#: Spots tried for a way out of a cycle of waits (_evade).
EVADE_TRIES = 6
#: Parking spots tried, best first, for one whose way there no robot that will not move blocks.
PARK_TRIES = 5
#: Work is cut this much beyond the keep-out round a robot that will not move, so the cut ends lie
#: where transits may go (they keep 0.1 m beyond the keep-out).
CUT_EXTRA_M = 0.3


@dataclass(frozen=True, slots=True)
class FleetParams:
    min_separation_m: float = 2.5
    #: How far a robot may be off its path (tracking, corner arcs inside the polyline), m.
    margin_m: float = 0.5
    #: Grants are made while the robot is this far from the end of what it holds (m).
    lookahead_m: float = 10.0
    #: Spacing of hold points along working segments (m).
    piece_m: float = 5.0
    #: Hold points keep this far from a working segment's ends (so off the headland turns), m.
    hold_clear_m: float = 4.5
    #: A robot held this long by claims that do not move detours around them (s).
    stall_s: float = 20.0
    #: Below this speed a robot counts as standing (m/s).
    standing_mps: float = 0.05
    #: A robot down this long stands for good, whatever speed it reports (s): an estimate's
    #: speed may never fall below standing_mps, and a lost link is taken to coast 6 s.
    settle_s: float = 10.0
    #: A robot this near the end of the segment it is on has left it: it no longer holds that
    #: row's lane (m).
    row_left_m: float = 0.3
    #: A way out of a cycle of waits keeps clear of this much of each other robot's path ahead
    #: of it (m).
    evade_ahead_m: float = 40.0
    #: A task ending in a dead end beside a robot that will not move is cut back this much at a
    #: time (two corner legs, m), at most max_trims times for one path.
    trim_m: float = 4.4
    max_trims: int = 6

    def __post_init__(self) -> None:
        for name in (
            "min_separation_m",
            "lookahead_m",
            "piece_m",
            "stall_s",
            "settle_s",
            "row_left_m",
            "evade_ahead_m",
            "trim_m",
        ):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"{name} must be a positive number, got {v!r}")
        if not (math.isfinite(self.margin_m) and self.margin_m >= 0.0):
            raise ValueError(f"margin_m must be ≥ 0, got {self.margin_m!r}")
        if isinstance(self.max_trims, bool) or not (
            isinstance(self.max_trims, int) and self.max_trims >= 0
        ):
            raise ValueError(f"max_trims must be an integer ≥ 0, got {self.max_trims!r}")

    @property
    def clearance_m(self) -> float:
        return self.min_separation_m + 2.0 * self.margin_m


@dataclass(frozen=True, slots=True)
class RobotState:
    """What the supervisor knows of one robot."""

    x_m: float
    y_m: float
    v_mps: float = 0.0
    #: Stopped for good: failsafe stop, lost link, a restart not resumed.
    down: bool = False


@dataclass(frozen=True, slots=True)
class Command:
    """For one robot: waypoints to append to its route, then whether to (re)enter auto."""

    robot: str
    append: tuple[XY, ...] = ()
    auto: bool = False
    abort: bool = False


@dataclass(slots=True)
class _Robot:
    name: str
    path: RobotPath
    #: Waypoints of the path already sent (the grant ends at points[sent - 1]).
    sent: int = 0
    seg: int = 0
    s: float = 0.0
    pos: XY = (0.0, 0.0)
    v: float = 0.0
    down: bool = False
    #: When it was first reported down (s).
    down_since: float | None = None
    #: Down and come to a standstill: its spot is final and its work has been reassigned.
    settled: bool = False
    started: bool = False
    #: Task ids in path order with the index of their first and last path point.
    spans: list[tuple[Task, int, int]] = field(default_factory=list)
    held_since: float | None = None
    holds: int = 0
    hold_time_s: float = 0.0
    blocked_by: set[str] = field(default_factory=set)
    #: Held in a cycle of waits, it found no way out of the others' way (_evade).
    no_way_out: bool = False
    parked: bool = False
    #: Path points its held claims have held a disc round (corners it may drive wide), with
    #: the disc's radius (m).
    disc_corners: dict[int, float] = field(default_factory=dict)

    @property
    def grant_end_s(self) -> float:
        return self.path.cum[max(self.sent - 1, 0)]

    @property
    def done(self) -> bool:
        return not self.down and self.sent >= len(self.path.points) and self.at_end

    @property
    def at_end(self) -> bool:
        return self.path.cum[-1] - self.s < 0.3


class Supervisor:
    def __init__(
        self,
        plan: FieldPlan,
        names: Sequence[str],
        vehicle: VehicleParams,
        params: FleetParams | None = None,
        starts: Sequence[XY | None] | None = None,
        speed_scale: float = 1.0,
    ) -> None:
        if not names:
            raise ValueError("a fleet needs at least one robot")
        if len(set(names)) != len(names):
            raise ValueError(f"robot names must differ, got {list(names)!r}")
        self.params = params if params is not None else FleetParams()
        self.plan = plan
        self.vehicle = vehicle
        self.needs: TurnNeeds = turn_needs(vehicle)
        self.work: FleetWork = split_work(plan, len(names), vehicle, speed_scale)
        self.aborted = False
        self.reassigned_rows = 0
        self.dropped_m = 0.0
        #: Robots that will not move (down, or finished): name → where they stand.
        self._obstacles: dict[str, XY] = {}
        self._space = self._make_space()
        self.robots: dict[str, _Robot] = {}
        arcs = list(self.work.arcs)
        for k, name in enumerate(names):
            p = RobotPath()
            given = starts[k] if starts is not None and k < len(starts) else None
            start = given if given is not None else self.default_start(k)
            p.start(start)
            r = _Robot(name, p, pos=start)
            self.robots[name] = r
            if k < len(arcs):
                self._append_task(r, arcs[k])
        self._assign_blocks()
        for r in self.robots.values():
            r.path.finish()

    # --- set-up ---------------------------------------------------------------------------
    def default_start(self, k: int) -> XY:
        """Robot k's start when the scenario gives none: the beginning of its headland arc (or
        of its row block, for a field without headland passes)."""
        if k < len(self.work.arcs):
            return self.work.arcs[k].points[0]
        block = self.work.blocks[k] if k < len(self.work.blocks) else ()
        if block:
            return block[0].points[0]
        return self.plan.waypoints[0]

    def default_heading(self, k: int) -> float:
        """Heading (rad CCW from east) along the first segment of robot k's default start."""
        if k < len(self.work.arcs):
            a, b = self.work.arcs[k].points[:2]
        elif k < len(self.work.blocks) and self.work.blocks[k]:
            a, b = self.work.blocks[k][0].points[:2]
        else:
            a, b = self.plan.waypoints[:2]
        return math.atan2(b[1] - a[1], b[0] - a[0])

    def _make_space(self) -> TransitSpace:
        # Transits keep their centre line keep_out + 0.1 m from a robot that will not move: a
        # polygon round it with that inradius. Its corners stay sharp in the transit space (it is
        # not widened by the body), so a transit round it has legs long enough for its corners
        # to be drivable: an undrivable one would be claimed with a 4.5 m disc, which would
        # reach the robot it goes round, and the robot going round would wait for good.
        holes = [_ring_polygon(p, self._keep_out_m + 0.1) for p in self._obstacles.values()]
        keep = shapely.union_all(holes) if holes else None
        return TransitSpace(
            self.plan.field, self.needs.body_reach_m, self.needs.body_half_width_m, keep
        )

    def _assign_blocks(self) -> None:
        """Give each robot a row block. When the arcs end on the innermost pass, robots keep
        going round it, the convoy's way, to the point nearest their block's first row: blocks
        are dealt in the loop's order, rotated so the longest such approach is shortest, and no
        robot crosses unworked rows to get to its block. Otherwise the nearest block, greedily."""
        blocks = [b for b in self.work.blocks if b]
        robots = list(self.robots.values())
        if self.work.arcs_end_on_loop and len(self.work.arcs) == len(robots):
            loop = self.work.loops[-1]
            c = loop.length
            s_r = [loop.project(Point(r.path.end)) for r in robots]
            s_b = [loop.project(Point(b[0].points[0])) for b in blocks]
            ro = sorted(range(len(robots)), key=lambda i: s_r[i])
            bo = sorted(range(len(blocks)), key=lambda j: s_b[j])
            best: tuple[float, int] | None = None
            for rot in range(len(robots)):
                worst = 0.0
                for k, i in enumerate(ro):
                    if k < len(bo):
                        j = bo[(k + rot) % len(bo)]
                        worst = max(worst, (s_b[j] - s_r[i]) % c)
                if best is None or worst < best[0]:
                    best = (worst, rot)
            assert best is not None
            for k, i in enumerate(ro):
                if k >= len(bo):
                    continue
                j = bo[(k + best[1]) % len(bo)]
                r = robots[i]
                ahead = (s_b[j] - s_r[i]) % c
                if ahead > self.params.piece_m:
                    # On worked headland, the convoy's way: a robot may wait anywhere on it.
                    for q in _loop_points(loop, s_r[i], s_r[i] + ahead):
                        r.path.add(q, TRANSIT, None, -1, 0)
                        r.path.holdable[-1] = True
                for t in blocks[j]:
                    self._append_task(r, t)
            return
        pairs = sorted(
            (math.dist(r.path.end, b[0].points[0]), i, j)
            for i, b in enumerate(blocks)
            for j, r in enumerate(robots)
        )
        used_b: set[int] = set()
        used_r: set[int] = set()
        for _, i, j in pairs:
            if i in used_b or j in used_r:
                continue
            used_b.add(i)
            used_r.add(j)
            for t in blocks[i]:
                self._append_task(robots[j], t)

    def _append_task(self, r: _Robot, task: Task, as_given: bool = False) -> None:
        """Append a task to a robot's path: by the plan's own lead-in when the robot comes
        straight from the task before it in the plan, else by a transit (`as_given`: a row is
        worked the way it is given)."""
        p = r.path
        prm = self.params
        prev = r.spans[-1][0] if r.spans else None
        straight = prev is not None and _follows(prev, task, p.end)
        if task.kind == ROW_TASK and not straight and not as_given:
            task = self._oriented(task, p.end)
        lane = (task.lane_m, *self._along(task)) if task.kind != ARC_TASK else None
        phase = 0 if task.kind == ARC_TASK else 1
        start = task.points[0]
        if straight:
            # The plan's turn: its points after the previous row's end, then this row's start.
            if task.lead:
                for q, k in zip((*task.lead[1:], start), task.lead_kinds, strict=True):
                    p.add(q, k, None, -1, phase)
        elif math.dist(p.end, start) <= 2.0 * self.needs.min_leg_m and self._space.clear(
            p.end, start
        ):
            # Close by (the convoy's approach ends where the row's line meets the innermost
            # pass): one corner onto the row. On the row's own line, the row starts right there
            # (a waypoint a few decimetres on would leave the corner no room). Not through the
            # keep-out round a robot that will not move: between two pieces cut round it, such a
            # corner came 3.4 m from it (a stall on the strip); a transit goes round instead.
            if not _on_line(p.end, task.points[0], task.points[1]):
                p.add(start, TRANSIT, None, -1, phase)
        elif math.dist(p.end, start) > 1e-6:
            pts = self._transit(p, task)
            for q in pts[:-1]:
                p.add_densified(q, TRANSIT, None, -1, prm.piece_m, prm.hold_clear_m, phase)
            p.add(pts[-1], TRANSIT, None, -1, phase)
        i0 = len(p.points) - 1
        for q, k in zip(task.points[1:], task.kinds, strict=True):
            p.add_densified(q, k, lane, task.id, prm.piece_m, prm.hold_clear_m, phase)
        r.spans.append((task, i0, len(p.points) - 1))

    def _along(self, task: Task) -> tuple[float, float]:
        """A row task's extent along the rows (m): a piece of a row cut round a robot that will
        not move claims its own extent, not the whole row's. With the whole row's, a robot
        standing at the end of a 2 m piece held the row's other piece, 70 m away, from another
        robot (a stall on the strip at 120 s)."""
        c, s = math.cos(self.work.row_dir_rad), math.sin(self.work.row_dir_rad)
        xs = [c * q[0] + s * q[1] for q in task.points]
        return min(xs), max(xs)

    def _oriented(self, task: Task, here: XY) -> Task:
        """A row reached by a transit may be worked either way: towards a robot that will not
        move when one stands near it (the row then ends at the cut round it and the robot leaves
        sideways, never passing it), else from the end nearer to where the robot comes from."""
        a, b = task.points[0], task.points[-1]
        spots = list(self._obstacles.values())
        near = self.params.clearance_m + self.needs.min_leg_m + CUT_EXTRA_M
        if spots:
            da = min(math.dist(a, q) for q in spots)
            db = min(math.dist(b, q) for q in spots)
            if min(da, db) < near:
                flip = da < db
                return _reversed(task) if flip else task
        return _reversed(task) if math.dist(here, b) < math.dist(here, a) else task

    def _transit(self, p: RobotPath, task: Task) -> list[XY]:
        b = RouteBuilder()
        b.points = list(p.points[-2:]) if len(p.points) >= 2 else [p.end]
        b.kinds = [TRANSIT] * (len(b.points) - 1)
        a0, a1 = task.points[0], task.points[1]
        d = math.dist(a0, a1)
        into = ((a1[0] - a0[0]) / d, (a1[1] - a0[1]) / d) if d > 0 else (1.0, 0.0)
        out = self._escape(b.points)
        if out is not None:
            b.points = [b.points[-1], out]
        pts = cell_transit(self._space, b, a0, into, self.needs)
        pts = pts if out is None else [out, *pts]
        spots = list(self._obstacles.values())
        if not spots or len(b.points) < 2:
            return pts
        # Near a robot that will not move, the planner's choice (fewest undrivable corners, then
        # the shortest) may put its undrivable corner where the disc claimed round it reaches
        # that robot: the way would be blocked for good. A square step off to either side first
        # (as the planner's own, but judged by that) may leave a corner free of it.
        prev, here = b.points[-2], b.points[-1]
        after = (
            a0[0] + into[0] * 2.0 * self.needs.min_leg_m,
            a0[1] + into[1] * 2.0 * self.needs.min_leg_m,
        )
        if self._blocked_at([prev, here, *pts, after], 1, spots) is None:
            return pts
        d = math.dist(prev, here)
        ux, uy = ((here[0] - prev[0]) / d, (here[1] - prev[1]) / d) if d > 0 else (1.0, 0.0)
        for f in (1.0, 1.5, 2.0):
            for side in (1.0, -1.0):
                step = f * self.needs.min_leg_m
                q = (here[0] - side * uy * step, here[1] + side * ux * step)
                if not self._space.clear(here, q):
                    continue
                b2 = RouteBuilder()
                b2.points, b2.kinds = [here, q], [TRANSIT]
                alt = [q, *cell_transit(self._space, b2, a0, into, self.needs)]
                if self._blocked_at([prev, here, *alt, after], 1, spots) is None:
                    return alt
        return pts

    def _escape(self, way: Sequence[XY]) -> XY | None:
        """A first leg out of the keep-out round a robot that will not move, for a transit from
        `way[-1]` (None: it is not inside one). A robot may be held just outside the clearance
        of a robot that then stopped for good, inside the keep-out a transit must keep (the
        clearance + 0.1 m): the path finder found no way out of it and gave the straight line,
        which the stopped robot blocked for good (the strip's stall at 60 s). The leg keeps the
        clearance from every such robot, ends in the transit space, and its corner where the
        robot stands is drivable (the smallest turn, then the shortest leg)."""
        here = way[-1]
        spots = list(self._obstacles.values())
        ring = (self._keep_out_m + 0.1) / math.cos(math.pi / KEEP_OUT_SIDES) + 0.01
        outside = float(self.plan.field.distance(Point(here)))
        if outside <= 0.0 and not any(math.dist(here, q) < ring for q in spots):
            return None
        if self._space.safe.contains(Point(here)):
            return None
        # From outside (parked there, then given work again): back in across the boundary.
        area = self.plan.field.buffer(outside + 0.05) if outside > 0.0 else self.plan.field
        prev = way[-2] if len(way) >= 2 else None
        h0 = 0.0 if prev is None else math.atan2(here[1] - prev[1], here[0] - prev[0])
        leg0 = math.inf if prev is None else math.dist(prev, here)
        best: tuple[float, float, XY] | None = None
        for k in range(-12, 13):
            turn = math.radians(15.0 * k)
            for f in (1.0, 1.5, 2.0, 3.0):
                length = f * self.needs.min_leg_m
                q = (
                    here[0] + length * math.cos(h0 + turn),
                    here[1] + length * math.sin(h0 + turn),
                )
                key = (abs(turn), length, q)
                if best is not None and key[:2] >= best[:2]:
                    continue
                room = 0.5 * min(leg0, length) + 0.02
                if prev is not None and not corner_fits(self.needs, abs(turn), room):
                    continue
                if any(segment_projection(here, q, c)[1] < self._keep_out_m for c in spots):
                    continue
                if not self._space.safe.contains(Point(q)):
                    continue
                if not area.contains(LineString([here, q])):
                    continue
                best = key
        return None if best is None else best[2]

    # --- the step -------------------------------------------------------------------------
    def abort(self) -> None:
        """The operator's Abort: every robot stops; nothing more is granted."""
        self.aborted = True

    @property
    def finished(self) -> bool:
        """Every robot that is not down has driven all of its work (a robot down is counted
        once it stands and its work has been handed to the others)."""
        return all(r.done or r.settled for r in self.robots.values())

    @property
    def stuck(self) -> bool:
        """No robot is up (the field cannot be finished)."""
        return all(r.down for r in self.robots.values()) and not self.finished

    def step(self, t_s: float, states: Mapping[str, RobotState]) -> list[Command]:
        out: list[Command] = []
        if self.aborted:
            return [Command(n, abort=True) for n, r in self.robots.items() if not r.down]
        for name, r in self.robots.items():
            st = states.get(name)
            if st is None:
                continue
            r.pos = (st.x_m, st.y_m)
            r.v = st.v_mps
            if st.down and not r.down:
                r.down = True
                r.down_since = t_s
            if not r.settled:
                # Over everything granted: a robot cannot be beyond its grant.
                r.seg, r.s = r.path.project(r.pos, r.seg, max(r.sent - 2, r.seg))
                r.s = min(r.s, r.grant_end_s)
        for r in self.robots.values():
            if r.down and not r.settled and _settled(r, t_s, self.params):
                # Only once it stands: a robot stopped by a failsafe brakes on along its path
                # (its claim holds it meanwhile), and work cut round where it was reported down
                # came within the clearance of where it stood (the Iowa part-1 stall).
                r.settled = True
                self._reassign(r)
        # A robot yielded to, or parked and sent elsewhere, moves again: no longer an obstacle.
        stale = [n for n in self._obstacles if not (self.robots[n].down or self.robots[n].done)]
        stale = [n for n in stale if self.robots[n].held_since is None]
        if stale:
            for n in stale:
                del self._obstacles[n]
            self._space = self._make_space()
        for r in self.robots.values():
            if r.done and not r.parked:
                self._park(r)
        claims = {n: self._claim(r, hold=True) for n, r in self.robots.items()}
        for name, r in self.robots.items():
            if r.down:
                continue
            cmd = self._grant(t_s, r, claims)
            if cmd is not None:
                claims[name] = self._claim(r, hold=True)
                out.append(cmd)
        return out

    def _claim(self, r: _Robot, hold: bool = False) -> Claim:
        """The robot's claim: its position and the path from there to its grant end (None: it
        stands, and its spot is its only disc), the discs round the corners it may drive wide
        (where it may be off its path; None: none), and the lanes of the rows in it.
        `hold`: the claim is held (not a grant being tried): its discs are recorded in
        `r.disc_corners`."""
        p = r.path
        # Down but not yet standing for good: it still brakes along its path.
        coasting = r.down and not r.settled
        if r.sent == 0 or (r.down and not coasting) or r.done:
            # Standing for good, or with nothing more to drive: only its spot (no rows: a robot
            # parked at a row's end does not hold the rows beside it).
            return None, Point(r.pos), []
        # A robot just stopped by a failsafe still brakes along its path: its claim stays.
        end = r.sent - 1
        pts = [r.pos, p.point_at(r.seg, r.s), *p.points[r.seg + 1 : end + 1]]
        # A robot at the end of the segment it is on (a row's end, where it leaves by a transit)
        # no longer works that row: its lane is not held. Held, two robots standing at the ends
        # of neighbouring rows' pieces each waited for the other for good.
        first = r.seg + 1 if p.cum[min(r.seg + 1, end)] - r.s < self.params.row_left_m else r.seg
        lanes = [ln for ln in p.lanes[first:end] if ln is not None]
        uniq = [pts[0]]
        for q in pts[1:]:
            if math.dist(q, uniq[-1]) > 1e-9:
                uniq.append(q)
        geom: BaseGeometry = LineString(uniq) if len(uniq) >= 2 else Point(uniq[0])
        # A corner the corner planner cannot drive may be driven wide (the law's join swings out
        # where the corner has too little room): the claim holds a disc round it. The plan's own
        # corners all fit; the fleet's make such corners (transits, a headland arc cut or a lane
        # change just short of a corner).
        last = len(p.points) - 2
        corners = {j for j in range(max(r.seg + 1, 1), min(end, last) + 1)}
        wide = {j: SHARP_CORNER_REACH_M for j in corners if not self._drivable(p.points, j)}
        if hold:
            r.disc_corners.update(wide)
        discs = [Point(p.points[j]).buffer(wide[j], quad_segs=4) for j in sorted(wide)]
        return geom, (shapely.union_all(discs) if discs else None), lanes

    def _drivable(self, points: Sequence[XY], j: int) -> bool:
        """The corner planner can drive the corner at point j (it may take half of its shorter
        leg); the planner's own test (field.turns.corner_fits)."""
        room = 0.5 * min(math.dist(points[j - 1], points[j]), math.dist(points[j], points[j + 1]))
        # 2 cm of slack: the planner's own transits step off by exactly min_leg (room = half).
        return corner_fits(self.needs, math.radians(_turn_deg(points, j)), room + 0.02)

    def _conflicts(self, me: str, mine: Claim, claims: Mapping[str, Claim]) -> set[str]:
        # Rows nearer than the clearance are neighbours too: two robots on them could not pass.
        near = max(1.5 * self.work.width_m, self.params.clearance_m)
        prm = self.params
        geom, disc, lanes = mine
        hit: set[str] = set()
        for other, (g, od, ol) in claims.items():
            if other == me:
                continue
            # A path claim needs its robot's margin, a disc (where it may be, off its path, at
            # a corner) does not: path to path the clearance, a disc to a path the separation and
            # one margin, disc to disc the separation. A robot that stands has its spot as its
            # path and as a disc: it keeps moving robots' paths the clearance away (off the cut
            # round it, where their transits may go) and their discs the separation.
            a_path = geom if geom is not None else disc
            b_path = g if g is not None else od
            pairs = [(a_path, b_path, prm.clearance_m), (disc, od, prm.min_separation_m)]
            if geom is not None and g is not None:
                pairs += [
                    (disc, g, prm.min_separation_m + prm.margin_m),
                    (geom, od, prm.min_separation_m + prm.margin_m),
                ]
            if any(
                a is not None and b is not None and shapely.distance(a, b) < d for a, b, d in pairs
            ):
                hit.add(other)
                continue
            for lane, a0, a1 in lanes:
                if any(abs(lane - l2) < near and min(a1, b1) > max(a0, b0) for l2, b0, b1 in ol):
                    hit.add(other)
                    break
        return hit

    def _grant(
        self,
        t_s: float,
        r: _Robot,
        claims: Mapping[str, Claim],
    ) -> Command | None:
        p, prm = r.path, self.params
        n = len(p.points)
        standing = abs(r.v) < prm.standing_mps
        if r.sent >= n:
            return None
        if r.sent > 0 and r.grant_end_s - r.s >= prm.lookahead_m:
            return None
        need = r.s + prm.lookahead_m + prm.piece_m
        h = max(r.sent, 1)
        while h < n - 1 and not (p.holdable[h] and p.cum[h] >= need):
            h += 1
        old = r.sent
        r.sent = h + 1
        blockers = self._conflicts(r.name, self._claim(r), claims)
        near = next((j for j in range(max(old, 1), h) if p.holdable[j]), None)
        if blockers and near is not None:
            # Refused that far, a robot may still go as far as the nearest hold point: a way
            # out of others' way ends at one (_evade) short of the lookahead.
            r.sent = near + 1
            if not self._conflicts(r.name, self._claim(r), claims):
                h, blockers = near, set()
        if blockers:
            r.sent = old
            r.blocked_by = blockers
            if old > 0 and standing and r.grant_end_s - r.s < 0.5:
                if r.held_since is None:
                    r.held_since = t_s
                    r.holds += 1
                elif t_s - r.held_since >= prm.stall_s and self._static(blockers):
                    # Robots that will not move: its work is cut round them. In a cycle of
                    # robots each held by the next (two or more), the one whose name sorts last
                    # leaves the others' way and comes back; only if it finds no way out does
                    # it yield as before, its work cut round them.
                    permanent = {
                        b for b in blockers if self.robots[b].settled or self.robots[b].done
                    }
                    cycle = self._wait_cycle(r)
                    # The robots of the cycle that may still find a way out, last name first.
                    free = sorted((n for n in cycle if not self.robots[n].no_way_out), reverse=True)
                    # A robot done and parked in the way is sent elsewhere first (it parked
                    # before this one's path came by it); only if it stays is work cut round it.
                    permanent -= {b for b in permanent if self._repark(self.robots[b])}
                    if permanent:
                        self._detour(r, permanent)
                    elif free and r.name == free[0]:
                        r.no_way_out = not self._evade(r, claims)
                    elif cycle and not free and r.name == max(cycle):
                        self._detour(r, blockers & cycle)
                    r.hold_time_s += t_s - r.held_since
                    r.held_since = t_s
            return None
        if r.held_since is not None:
            r.hold_time_s += t_s - r.held_since
            r.held_since = None
        r.blocked_by = set()
        r.no_way_out = False
        first = not r.started
        r.started = True
        # The route's first waypoint is the robot's own start: the first grant sends it too.
        pts = tuple(p.points[old : h + 1])
        return Command(r.name, pts, auto=first or standing)

    def _wait_cycle(self, r: _Robot) -> set[str]:
        """The robots held in a cycle of waits with r (each held by the next, back to r), r
        among them; empty when r is on no such cycle."""

        def held(n: str) -> bool:
            o = self.robots[n]
            return o.held_since is not None and not (o.down or o.done)

        def reach(a: str) -> set[str]:
            seen, todo = {a}, [a]
            while todo:
                for b in self.robots[todo.pop()].blocked_by:
                    if b not in seen and held(b):
                        seen.add(b)
                        todo.append(b)
            return seen

        ahead = reach(r.name) - {r.name}
        back = {n for n in ahead if r.name in reach(n)}
        return back | {r.name} if back else set()

    def _evade(self, r: _Robot, claims: Mapping[str, Claim]) -> bool:
        """Leave the others' way: a transit to a spot clear of where they are and of their next
        stretch of path, then on with its own work from there. The spot is the nearest of the
        outer pass's points every piece_m clear of them by the clearance and a margin (else the
        farthest from them), of the first EVADE_TRIES whose way there is granted now. False:
        none (the path is left as it was)."""
        prm = self.params
        g = r.sent - 1
        p = r.path
        ahead: list[BaseGeometry] = [Point(q) for q in self._obstacles.values()]
        for o in self.robots.values():
            if o is r or o.down or o.done:
                continue
            stop = next(
                (
                    j
                    for j in range(o.seg, len(o.path.points))
                    if o.path.cum[j] > o.s + prm.evade_ahead_m
                ),
                len(o.path.points) - 1,
            )
            pts = [o.pos, *o.path.points[o.seg + 1 : stop + 1]]
            ahead.append(LineString(pts) if len(pts) >= 2 else Point(pts[0]))
        if not ahead or not self.plan.headlands:
            return False
        rest = shapely.union_all(ahead)
        ring = LineString(self.plan.headlands[0])
        k = max(1, int(ring.length / prm.piece_m))
        cands = [ring.interpolate(ring.length * i / k) for i in range(k)]
        score = [float(shapely.distance(c, rest)) for c in cands]
        want = prm.clearance_m + prm.margin_m
        order = sorted(
            range(len(cands)),
            key=lambda i: (
                score[i] < want,
                -score[i] if score[i] < want else 0.0,
                cands[i].distance(Point(r.pos)),
            ),
        )
        tail = _tail_from(r, g)
        saved = _snapshot(r)
        self._rebuild(r, g, [])
        spots = list(self._obstacles.values())
        n0 = len(p.points)
        for i in order[:EVADE_TRIES]:
            c = (float(cands[i].x), float(cands[i].y))
            if math.dist(c, p.end) < prm.piece_m:
                continue
            for q in self._transit(p, Task(-1, "evade", (c, c), (TRANSIT,), 0.0)):
                p.add(q, TRANSIT, None, -1, 1)
            p.finish()
            n1 = len(p.points)
            # On with its work from there, the next row either way; not if robots that will not
            # move would block the way back for good. The way there is checked with the way on
            # appended: the corner at the spot is claimed by what follows it.
            flips = [tail]
            if tail and tail[0].kind == ROW_TASK:
                flips.append([_reversed(tail[0]), *tail[1:]])
            for k, way in enumerate(flips):
                spans = list(r.spans)
                for j, t in enumerate(way):
                    self._append_task(r, t, as_given=k > 0 and j == 0)
                p.finish()
                r.sent = n1
                ok = not self._conflicts(r.name, self._claim(r), claims) and (
                    not spots or self._blocked_at(p.points, g, spots) is None
                )
                r.sent = g + 1
                if ok:
                    return True
                p.truncate(n1)
                r.spans = spans
            p.truncate(n0)
        _restore(r, saved)
        return False

    def _repark(self, r: _Robot) -> bool:
        """A robot done, standing: parked again if a better spot than where it stands is found
        (True: it has a way there)."""
        if not r.done or r.down:
            return False
        n0 = len(r.path.points)
        self._park(r)
        return len(r.path.points) > n0

    def _park(self, r: _Robot) -> None:
        """A robot whose work is done leaves the others' way: to the spot (its own rows'
        midpoints, the outer headland pass every piece_m, or where it is) farthest from the work
        the others still have and from where the others stand or park."""
        r.parked = True
        others = [o for o in self.robots.values() if o is not r]
        ahead: list[BaseGeometry] = []
        for o in others:
            if o.down or o.done:
                ahead.append(Point(o.pos if not o.parked else o.path.end))
                continue
            pts = [o.pos, *o.path.points[o.seg + 1 :]]
            ahead.append(LineString(pts) if len(pts) >= 2 else Point(pts[0]))
            # Its claims will hold a disc round the corners it may drive wide: a spot near one
            # would block it for good.
            way = o.path.points
            ahead += [
                Point(way[j]).buffer(SHARP_CORNER_REACH_M, quad_segs=4)
                for j in range(max(o.seg + 1, 1), len(way) - 1)
                if not self._drivable(way, j)
            ]
        if not ahead:
            return
        rest = shapely.union_all(ahead)
        cands: list[XY] = [r.pos]
        for t, _, _ in r.spans:
            if t.kind != ARC_TASK and len(t.points) >= 2:
                a, b = t.points[0], t.points[-1]
                cands.append(((a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0))
        if self.plan.headlands:
            ring = LineString(self.plan.headlands[0])
            k = max(1, int(ring.length / self.params.piece_m))
            for i in range(k):
                q = ring.interpolate(ring.length * i / k)
                cands.append((q.x, q.y))
        score = [float(shapely.distance(Point(c), rest)) for c in cands]
        best = max(range(len(cands)), key=lambda i: (score[i], -i))
        want = self.params.clearance_m + self.params.margin_m
        if score[0] >= want:
            return
        if score[best] < want:
            # Nowhere in the field is clear of the others' work: just outside the boundary,
            # beyond the body's reach (its body then counts in outside_m2).
            ext = self.plan.field.exterior
            off = self.needs.body_reach_m + 0.3
            k = max(1, int(ext.length / self.params.piece_m))
            outside = self.plan.field.buffer(off, quad_segs=4).exterior
            for i in range(k):
                at = ext.interpolate(ext.length * i / k)
                far = outside.interpolate(outside.project(at))
                cands.append((far.x, far.y))
                score.append(float(shapely.distance(far, rest)))
            best = max(range(len(cands)), key=lambda i: (score[i], -i))
        p = r.path
        spots = list(self._obstacles.values())
        n0 = len(p.points)
        # The best spots first; a way there that a robot that will not move would block for good
        # (a corner driven wide beside it) is not taken: it stays, or tries the next best.
        order = sorted(range(len(cands)), key=lambda i: (-score[i], i))
        for i in order[:PARK_TRIES]:
            if score[i] <= score[0] + 1e-6:
                return
            task = Task(-1, "park", (cands[i], cands[i]), (TRANSIT,), 0.0)
            for spot in self._transit(p, task):
                p.add(spot, TRANSIT, None, -1, 1)
            if not spots or self._blocked_at(p.points, n0 - 1, spots) is None:
                p.finish()
                return
            p.truncate(n0)
        p.finish()

    def _in_convoy(self, r: _Robot) -> bool:
        """The robot is up and has headland work (phase 0) ahead of it."""
        if r.down:
            return False
        ph = r.path.phase
        last = max((i for i, v in enumerate(ph) if v == 0), default=-1)
        return last >= 0 and r.s < r.path.cum[last + 1] - 0.3

    def _static(self, names: set[str]) -> bool:
        """Claims that will not move by themselves: robots down, finished or held."""
        for n in names:
            o = self.robots[n]
            if not (o.settled or o.done or o.held_since is not None):
                return False
        return True

    def _rebuild(self, r: _Robot, g: int, tasks: list[Task], as_given: int = 0) -> None:
        """Keep the path up to point g, then the given tasks (the first `as_given` of them
        worked the way they are given)."""
        p = r.path
        kept = []
        for t, i0, i1 in r.spans:
            if i1 <= g:
                kept.append((t, i0, i1))
            elif i0 < g:
                kept.append((t, i0, g))
        p.truncate(g + 1)
        r.spans = kept
        # A way to a parking spot is cut off with the rest: it parks again when done.
        r.parked = False
        for i, t in enumerate(tasks):
            self._append_task(r, t, as_given=i < as_given)
        p.finish()

    def _detour(self, r: _Robot, blockers: set[str]) -> None:
        """Leave out of the robot's remaining work what lies within reach of robots that will not
        move (down or finished): its tasks are cut round their spots (the parts cut are dropped,
        `dropped_m`) and joined again by transits that keep clear of them."""
        for b in blockers:
            # Where it stands now: a robot stopped by a failsafe coasts on after it is reported.
            self._obstacles[b] = self.robots[b].pos
        spots = [self._obstacles[b] for b in blockers]
        self._space = self._make_space()
        g = r.sent - 1
        tail, lost = _cut_tasks(_tail_from(r, g), spots, self._keep_out_m + CUT_EXTRA_M)
        self.dropped_m += lost
        self._rebuild(r, g, tail)
        self._clear_path(r)

    def _clear_path(self, r: _Robot) -> None:
        """Make what the robot has not been granted yet a path that robots that will not move
        never block: its work cut round their spots, and then, while a segment still comes
        within the clearance of one or a corner it may drive wide within the disc's reach and
        the separation, the task that segment or corner leads into is left out (`dropped_m`;
        seen: a 2.6 m piece of headland in a pocket between a stopped robot and the boundary,
        reachable only through corners the corner planner cannot drive). Without it the robot
        waited for good, the stall detour giving the same path again."""
        spots = list(self._obstacles.values())
        g = max(r.sent - 1, 0)
        if not spots or self._blocked_at(r.path.points, g, spots) is None:
            return
        tail, lost = _cut_tasks(_tail_from(r, g), spots, self._keep_out_m + CUT_EXTRA_M)
        self.dropped_m += lost
        self._rebuild(r, g, tail)
        tries: dict[tuple[int, frozenset[XY]], int] = {}
        trims = 0
        # A task ending this near a spot (or as far as it was trimmed) has its way out's first
        # corners within the reach of a disc round them.
        cut_m = SHARP_CORNER_REACH_M + self.params.min_separation_m
        for _ in range(3 * len(r.spans) + 3 + self.params.max_trims):
            k = self._blocked_at(r.path.points, g, spots)
            if k is None:
                return
            p = r.path
            m = next((i for i, (_, _, i1) in enumerate(r.spans) if i1 > k), None)
            if m is None:
                # Past its last task (the way to a parking spot): it stops after its work.
                last = max((i1 for _, _, i1 in r.spans), default=g)
                self._rebuild(r, max(g, last), [])
                continue
            t, i0, i1 = r.spans[m]
            # From the end of the task before: the way into this one is what is re-planned.
            g2 = max(g, r.spans[m - 1][2]) if m > 0 else g
            rest = _tail_from(r, g2)
            if i0 < g or not rest:
                # The task under way: what is left of it goes.
                self.dropped_m += p.cum[i1] - p.cum[max(i0, g)]
                self._rebuild(r, g, _tail_from(r, g, skip=m))
                continue
            key = (t.id, frozenset((t.points[0], t.points[-1])))
            n = tries.get(key, 0)
            tries[key] = n + 1
            first, others = rest[0], rest[1:]
            if n == 0:
                # Worked the other way, it is reached by another way (a piece of headland too:
                # away from the convoy, the claims keep robots apart whichever way it goes).
                self._rebuild(r, g2, [_reversed(first), *others], as_given=1)
            elif n <= 1 and others:
                # After the others: from another task's end.
                self._rebuild(r, g2, [*others, first])
            elif (
                m > 0
                and r.spans[m - 1][2] <= k < i0
                and r.spans[m - 1][2] > g
                and trims < self.params.max_trims
                and min(math.dist(p.points[r.spans[m - 1][2]], q) for q in spots)
                < cut_m + trims * self.params.trim_m
            ):
                # Whatever comes next, the way out of the task before is blocked: it ends beside
                # a spot (worked towards it, into a dead end: every way out turns back, or turns
                # within the disc's reach of it). That task ends earlier, where a way out can
                # turn (seen: a whole row left out behind a row piece ending so).
                trims += 1
                g3 = max(g, r.spans[m - 1][1])
                head, *after = _tail_from(r, g3)
                short = _trimmed(head, self.params.trim_m)
                self.dropped_m += head.length_m - (short.length_m if short is not None else 0.0)
                self._rebuild(r, g3, [short, *after] if short is not None else after, 1)
            else:
                self.dropped_m += first.length_m
                self._rebuild(r, g2, others)

    def _blocked_at(self, pts: Sequence[XY], g: int, spots: Sequence[XY]) -> int | None:
        """The first point k ≥ g of a path whose segment to k + 1 comes within the clearance of
        a spot, or whose corner, if the corner planner cannot drive it (claimed with a disc),
        lies within the disc's reach and the separation of one; None: the path is clear."""
        prm = self.params
        reach = SHARP_CORNER_REACH_M + prm.min_separation_m
        for k in range(g, len(pts) - 1):
            if any(segment_projection(pts[k], pts[k + 1], q)[1] < prm.clearance_m for q in spots):
                return k
            if (
                k >= 1
                and any(math.dist(pts[k], q) < reach for q in spots)
                and not self._drivable(pts, k)
            ):
                return k
        return None

    @property
    def _keep_out_m(self) -> float:
        """How near a robot that will not move (or is yielded to) a moving one may come (m):
        the clearance, as between any two claims."""
        return self.params.clearance_m

    def _reassign(self, dead: _Robot) -> None:
        """A robot down for good: its spot becomes an obstacle; its remaining work is split by
        time among the others, the nearest robot taking the first share."""
        self._obstacles[dead.name] = dead.pos
        self._space = self._make_space()
        orphans, lost = _cut_tasks(
            _tail_tasks(dead, dead.seg, dead.pos), [dead.pos], self._keep_out_m + CUT_EXTRA_M
        )
        self.dropped_m += lost
        alive = [r for r in self.robots.values() if not r.down]
        if not orphans:
            for r in alive:
                self._clear_path(r)
            return
        if not alive:
            return
        self.reassigned_rows += sum(1 for t in orphans if t.kind != ARC_TASK)
        cuts = _split_by([t.est_s for t in orphans], len(alive))
        groups = [orphans[cuts[k] : cuts[k + 1]] for k in range(len(alive))]
        taken: set[str] = set()
        for grp in groups:
            if not grp:
                continue
            r = min(
                (a for a in alive if a.name not in taken),
                key=lambda a: math.dist(a.path.end, grp[0].points[0]),
            )
            taken.add(r.name)
            for t in grp:
                self._append_task(r, t)
            r.path.finish()
        # Work of the others' own that now passes it is cut round it at once, not after a stall.
        for r in alive:
            self._clear_path(r)

    # --- figures --------------------------------------------------------------------------
    def holds(self) -> tuple[int, float]:
        return (
            sum(r.holds for r in self.robots.values()),
            sum(r.hold_time_s for r in self.robots.values()),
        )


_Snapshot = tuple[RobotPath, list[tuple[Task, int, int]], bool]


def _snapshot(r: _Robot) -> _Snapshot:
    return copy.deepcopy(r.path), list(r.spans), r.parked


def _restore(r: _Robot, snap: _Snapshot) -> None:
    r.path, spans, r.parked = snap
    r.spans = list(spans)


def _settled(r: _Robot, t_s: float, prm: FleetParams) -> bool:
    """A robot down for good has come to a standstill (or has nothing granted to brake along,
    or has been down settle_s)."""
    since = r.down_since if r.down_since is not None else t_s
    return abs(r.v) < prm.standing_mps or r.sent == 0 or t_s - since >= prm.settle_s


def _follows(prev: Task, task: Task, here: XY) -> bool:
    """The robot, at `here` at the end of `prev`, comes straight from the task before `task` in
    the plan, at the end the plan's turn into `task` starts from. A previous row worked the other
    way (towards a robot that will not move) or cut short ends elsewhere: the plan's turn would
    then begin with a reversal on the spot and run back along the row, so a transit is made."""
    if task.lead_from != prev.id or math.dist(here, prev.points[-1]) >= 1e-6:
        return False
    origin = task.lead[0] if task.lead else task.points[0]
    return math.dist(here, origin) < 1e-6


def _ring_polygon(c: XY, inradius: float) -> Polygon:
    """A regular polygon of KEEP_OUT_SIDES sides round c, its sides `inradius` from it."""
    half = math.pi / KEEP_OUT_SIDES
    r = inradius / math.cos(half)
    return Polygon(
        [
            (c[0] + r * math.cos(half + 2.0 * half * k), c[1] + r * math.sin(half + 2.0 * half * k))
            for k in range(KEEP_OUT_SIDES)
        ]
    )


def _reversed(t: Task) -> Task:
    return Task(t.id, t.kind, t.points[::-1], t.kinds[::-1], t.est_s, t.lane_m, t.along_m)


def _turn_deg(points: Sequence[XY], j: int) -> float:
    """How far the path turns at point j (deg)."""
    return abs(math.degrees(turn_angle(points[j - 1], points[j], points[j + 1])))


def _on_line(q: XY, a: XY, b: XY, tol_m: float = 0.05) -> bool:
    """q lies on the line through a and b, behind a (a row's extension backwards)."""
    d = math.dist(a, b)
    if d <= 0:
        return False
    ux, uy = (b[0] - a[0]) / d, (b[1] - a[1]) / d
    along = (q[0] - a[0]) * ux + (q[1] - a[1]) * uy
    across = -(q[0] - a[0]) * uy + (q[1] - a[1]) * ux
    return along <= 0.0 and abs(across) <= tol_m


def _cut_tasks(
    tasks: Sequence[Task], spots: Sequence[XY], radius: float
) -> tuple[list[Task], float]:
    """The tasks without what lies within `radius` of the spots: each cut into the pieces left
    (pieces under 1 m are dropped too), and the length dropped."""
    if not spots:
        return list(tasks), 0.0
    keep_out = shapely.union_all([Point(q).buffer(radius, quad_segs=8) for q in spots])
    out: list[Task] = []
    lost = 0.0
    for t in tasks:
        line = LineString(t.points)
        if line.distance(keep_out) >= 1e-9:
            out.append(t)
            continue
        left = line.difference(keep_out)
        # A task wholly inside the keep-out leaves an empty line, which has no first point.
        parts = [
            g
            for g in getattr(left, "geoms", [left])
            if isinstance(g, LineString) and not g.is_empty
        ]
        kept = 0.0
        for part in sorted(parts, key=lambda g: line.project(Point(g.coords[0]))):
            if part.length < 1.0:
                continue
            pts = tuple((float(x), float(y)) for x, y, *_ in part.coords)
            kinds = tuple(_kind_at(t, line, pts[i], pts[i + 1]) for i in range(len(pts) - 1))
            pts, kinds = _straightened(pts, kinds)
            est = t.est_s * part.length / max(line.length, 1e-9)
            out.append(Task(t.id, t.kind, pts, kinds, est, t.lane_m, t.along_m))
            kept += part.length
        lost += line.length - kept
    return out, lost


def _trimmed(t: Task, cut_m: float) -> Task | None:
    """The task without its last cut_m metres (None: less than 1 m would be left)."""
    line = LineString(t.points)
    keep = line.length - cut_m
    if keep < 1.0:
        return None
    pts: list[XY] = [t.points[0]]
    kinds: list[str] = []
    acc = 0.0
    for i in range(len(t.points) - 1):
        a, b = t.points[i], t.points[i + 1]
        d = math.dist(a, b)
        if acc + d >= keep:
            f = (keep - acc) / d if d > 0 else 0.0
            pts.append((a[0] + (b[0] - a[0]) * f, a[1] + (b[1] - a[1]) * f))
            kinds.append(t.kinds[i])
            break
        pts.append(b)
        kinds.append(t.kinds[i])
        acc += d
    est = t.est_s * keep / max(line.length, 1e-9)
    return Task(t.id, t.kind, tuple(pts), tuple(kinds), est, t.lane_m, t.along_m)


def _straightened(
    pts: tuple[XY, ...], kinds: tuple[str, ...]
) -> tuple[tuple[XY, ...], tuple[str, ...]]:
    """A piece of a robot's path as a task again: without the points inside straight runs of one
    kind (its former hold points). Kept, a piece cut short ended in a stub of a few decimetres,
    whose corner into the transit leaving it could not be driven, and the disc claimed round
    that corner reached the stopped robot the cut was made round (a stall on the strip)."""
    if len(pts) < 3:
        return pts, kinds
    out, ks = [pts[0]], []
    for i in range(1, len(pts)):
        if i < len(pts) - 1 and kinds[i - 1] == kinds[i] and _straight(out[-1], pts[i], pts[i + 1]):
            continue
        out.append(pts[i])
        ks.append(kinds[i - 1])
    return tuple(out), tuple(ks)


def _straight(a: XY, b: XY, c: XY, tol_m: float = 1e-6) -> bool:
    """b lies on the segment from a to c."""
    d = math.dist(a, c)
    if d <= 0.0:
        return False
    cross = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
    along = (b[0] - a[0]) * (c[0] - a[0]) + (b[1] - a[1]) * (c[1] - a[1])
    return abs(cross) / d <= tol_m and 0.0 < along < d * d


def _kind_at(t: Task, line: LineString, a: XY, b: XY) -> str:
    """The kind of the task's segment under the middle of a piece's segment."""
    mid = Point((a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0)
    s = line.project(mid)
    acc = 0.0
    for i in range(len(t.points) - 1):
        acc += math.dist(t.points[i], t.points[i + 1])
        if s <= acc + 1e-9:
            return t.kinds[i]
    return t.kinds[-1]


def _loop_points(loop: LineString, a: float, b: float) -> list[XY]:
    """Points of a closed loop from arc length a to b (wrapping), every few metres."""
    c = loop.length
    n = max(1, math.ceil((b - a) / 3.0))
    out = []
    for i in range(1, n + 1):
        q = loop.interpolate((a + (b - a) * i / n) % c)
        out.append((float(q.x), float(q.y)))
    return out


def _tail_from(r: _Robot, g: int, skip: int = -1) -> list[Task]:
    """The work on a robot's path after point g, as tasks (the one under way cut at g), but for
    its task number `skip`."""
    out: list[Task] = []
    p = r.path
    for m, (t, i0, i1) in enumerate(r.spans):
        if i1 <= g or m == skip:
            continue
        if i0 >= g:
            out.append(t)
            continue
        pts, kinds = _straightened(tuple(p.points[g : i1 + 1]), tuple(p.kinds[g:i1]))
        left = p.cum[i1] - p.cum[g]
        if len(pts) >= 2 and left > 0.5:
            est = t.est_s * left / max(t.length_m, 1e-9)
            out.append(Task(t.id, t.kind, pts, kinds, est, t.lane_m, t.along_m))
    return out


def _tail_tasks(r: _Robot, seg: int, pos: XY) -> list[Task]:
    """The work left on a robot's path from segment `seg` on, as tasks: whole tasks not begun,
    and the rest of the one under way (from the robot's projection on)."""
    out: list[Task] = []
    p = r.path
    for t, i0, i1 in r.spans:
        if i1 <= seg:
            continue
        if i0 >= seg + 1:
            out.append(t)
            continue
        pts, kinds = _straightened(
            (p.point_at(seg, r.s), *p.points[seg + 1 : i1 + 1]), tuple(p.kinds[seg:i1])
        )
        left = p.cum[i1] - r.s
        if len(pts) >= 2 and left > 1.0:
            out.append(
                Task(
                    t.id,
                    t.kind,
                    pts,
                    kinds,
                    t.est_s * left / max(t.length_m, 1e-9),
                    t.lane_m,
                    t.along_m,
                )
            )
    return out


__all__ = ["Command", "FleetParams", "RobotState", "Supervisor"]
