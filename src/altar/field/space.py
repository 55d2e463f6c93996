"""Building a route (waypoints with a kind per segment) and the space transits may use: where the
body's centre may go, a shortest inside path, and checks that corners are drivable."""

from __future__ import annotations

import heapq
import math

from shapely.geometry import LineString, Polygon
from shapely.geometry.base import BaseGeometry
from shapely.prepared import prep

from altar.field.rows import rings_xy
from altar.field.turns import TurnNeeds, corner_fits
from altar.planning.route import RouteParams
from altar.planning.segments import change_segment_distance, next_angle, turn_angle

XY = tuple[float, float]

ROW = "row"
TURN = "turn"
HEADLAND = "headland"
TRANSIT = "transit"
#: Segment kinds during which the implement works.
WORKING_KINDS = frozenset({ROW, HEADLAND})
#: Waypoints closer than this to the previous one are dropped (the route merges below 0.1 m).
MIN_WAYPOINT_GAP_M = 0.15
#: Transit path nodes: the safe area's vertices simplified by NODE_SIMPLIFY_M, from the safe area
#: shrunk by NODE_INSET_M (m).
NODE_SIMPLIFY_M = 0.2
NODE_INSET_M = 0.25


class RouteBuilder:
    def __init__(self) -> None:
        self.points: list[XY] = []
        self.kinds: list[str] = []

    @property
    def here(self) -> XY:
        return self.points[-1]

    def start(self, p: XY) -> None:
        self.points = [p]

    def to(self, p: XY, kind: str) -> None:
        if math.dist(p, self.points[-1]) < MIN_WAYPOINT_GAP_M:
            return
        self.points.append((float(p[0]), float(p[1])))
        self.kinds.append(kind)


class TransitSpace:
    """Where the body's centre may go, with a path finder for transits."""

    def __init__(
        self,
        field: Polygon,
        reach: float,
        half_width: float,
        keep_out: BaseGeometry | None = None,
    ) -> None:
        """`keep_out`: areas the body's centre must not enter, as given (not widened by the
        body: a polygon's sharp corners stay sharp, so a path round it has few corners)."""
        self.reach = reach
        self.field = prep(field)
        # Transits run straight between passes: the body's half width is their clearance.
        safe = field.buffer(-half_width * 0.999, quad_segs=4)
        self.safe = safe.difference(keep_out) if keep_out is not None else safe
        self._safe_p = prep(self.safe.buffer(1e-6))
        nodes: list[XY] = []
        # Path nodes from the safe area shrunk by more than the simplification moves a ring, so
        # that neighbouring nodes see each other (round a hole, a chord between two simplified
        # vertices of the safe area's own ring cuts into the hole's clearance).
        inset = self.safe.buffer(-NODE_INSET_M, quad_segs=4)
        for g in getattr(inset, "geoms", [inset]):
            if isinstance(g, Polygon) and not g.is_empty:
                simple = g.simplify(NODE_SIMPLIFY_M)
                for ring in rings_xy(simple if isinstance(simple, Polygon) else g):
                    nodes += [(float(x), float(y)) for x, y in ring[:-1]]
        self.nodes = nodes
        self._vis: dict[tuple[int, int], bool] = {}

    def clear(self, a: XY, b: XY) -> bool:
        return bool(self._safe_p.contains(LineString([a, b]))) if a != b else True

    def _visible(self, i: int, j: int, pts: list[XY]) -> bool:
        """clear() between two points of `pts` (a, b, then the nodes), cached between nodes."""
        if i < 2 or j < 2:
            return self.clear(pts[i], pts[j])
        key = (i, j) if i < j else (j, i)
        seen = self._vis.get(key)
        if seen is None:
            seen = self._vis[key] = self.clear(pts[i], pts[j])
        return seen

    def path(self, a: XY, b: XY) -> list[XY]:
        """Points after a up to b along a shortest visibility path inside the safe area (A*)."""
        if self.clear(a, b):
            return [b]
        pts = [a, b, *self.nodes]
        n = len(pts)
        dist = [math.inf] * n
        prev = [-1] * n
        dist[0] = 0.0
        heap = [(math.dist(a, b), 0)]
        done = [False] * n
        while heap:
            _, i = heapq.heappop(heap)
            if done[i]:
                continue
            done[i] = True
            if i == 1:
                break
            d = dist[i]
            for j in range(1, n):
                if done[j]:
                    continue
                nd = d + math.dist(pts[i], pts[j])
                if nd < dist[j] and self._visible(i, j, pts):
                    dist[j] = nd
                    prev[j] = i
                    heapq.heappush(heap, (nd + math.dist(pts[j], b), j))
        if prev[1] < 0:
            return [b]  # no inside path: the caller's containment check reports it
        out = [b]
        j = prev[1]
        while j > 0:
            out.append(pts[j])
            j = prev[j]
        return out[::-1]


def misfits(needs: TurnNeeds, points: list[XY]) -> int:
    """How many interior corners of a polyline the corner planner cannot drive (each may take
    half of its shorter leg)."""
    bad = 0
    for a, b, c in zip(points, points[1:], points[2:], strict=False):
        if not corner_fits(needs, turn_angle(a, b, c), 0.5 * min(math.dist(a, b), math.dist(b, c))):
            bad += 1
    return bad


def cell_transit(
    space: TransitSpace, b: RouteBuilder, start: XY, into: XY, needs: TurnNeeds
) -> list[XY]:
    """Points from the end of one cell's last row to the next cell's first row start.

    Leaving a row at more than 90° would end its work early (the change-segment distance grows
    as the turn sharpens), so where there is room the transit first steps off the row, square,
    towards the target, and arrives the same way: a step square to the new row, then its start.
    Of the candidates (steps of 1, 1.5 and 2 legs, either side, and the plain shortest inside
    path) the one with the fewest corners the corner planner cannot drive wins, then (when all
    its corners are drivable) one that ends no row's work early, then the shortest.
    """
    here = b.here
    prev = b.points[-2] if len(b.points) >= 2 else None
    direct = space.path(here, start)
    leg = needs.min_leg_m
    if prev is None:
        return direct
    ux, uy = here[0] - prev[0], here[1] - prev[1]
    n = math.hypot(ux, uy)
    ux, uy = ux / n, uy / n
    after = (start[0] + into[0] * 2.0 * leg, start[1] + into[1] * 2.0 * leg)

    def score(pts: list[XY]) -> tuple[int, bool, float]:
        full = [prev, here, *pts, after]
        length = sum(math.dist(a, c) for a, c in zip([here, *pts], pts, strict=False))
        bad = misfits(needs, full)
        # Work lost counts only between drivable candidates: an undrivable corner is a loop,
        # and the shortest such transit loops least.
        lost = bad == 0 and work_lost_m(prev, here, pts[0], needs) > LOST_WORK_TOL_M
        return bad, lost, length

    best = direct
    best_key = score(direct)
    for step in (leg, 1.5 * leg, 2.0 * leg):
        if best_key[:2] == (0, False):
            break
        for s1 in (1.0, -1.0):
            out = (here[0] - s1 * uy * step, here[1] + s1 * ux * step)
            if not space.clear(here, out):
                continue
            for s2 in (1.0, -1.0):
                lead = (start[0] - s2 * into[1] * step, start[1] + s2 * into[0] * step)
                if not space.clear(lead, start):
                    continue
                mid = space.path(out, lead)
                pts = [out, *mid, start]
                legs = zip([out, *mid], [*mid, start], strict=True)
                if not all(space.clear(a, c) for a, c in legs):
                    continue
                key = score(pts)
                if key < best_key:
                    best, best_key = pts, key
    return best


#: Work a transit may end early (m of row) before a step-off is preferred.
LOST_WORK_TOL_M = 0.05


def work_lost_m(prev: XY, here: XY, nxt: XY, needs: TurnNeeds) -> float:
    """How much of the row prev→here goes unworked when the route turns to nxt at its end: the
    vehicle belongs to the next segment from the change-segment distance before the corner
    (simulation.md), and past 90° that is more than the row's overrun."""
    rp = RouteParams()
    change = change_segment_distance(
        next_angle(prev, here, nxt),
        math.dist(prev, here),
        rp.turn_radius_m,
        rp.min_change_distance_m,
    )
    return max(0.0, change - needs.overrun_m)


def turn_inside(space: TransitSpace, legs: list[XY]) -> bool:
    return bool(space.field.contains(LineString(legs).buffer(space.reach, quad_segs=4)))
