"""Headland passes: rings inside the boundary, the order they are run in and where each is
entered, so that every transit onto a ring turns gently and its corners are drivable."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry import LineString, Point, Polygon
from shapely.prepared import PreparedGeometry, prep

from altar.field.space import (
    HEADLAND,
    MIN_WAYPOINT_GAP_M,
    TRANSIT,
    XY,
    RouteBuilder,
    TransitSpace,
    misfits,
)
from altar.field.turns import TRACKING_MARGIN_M, TurnNeeds, corner_room_array, corner_room_m
from altar.planning.segments import turn_angle

#: Headland rings drop vertices while the ring moves less than this (m): a boundary's many small
#: vertices make many short legs with corners the law cannot plan. Well within the corner
#: sweep's tracking margin (turns.TRACKING_MARGIN_M).
RING_SIMPLIFY_M = 0.05
#: Cost (m) of each rule a ring entry breaks (see ring_entry).
PENALTY_M = 1000.0
#: A mitred corner may come this much nearer the boundary than its pass (m): the vehicle cuts
#: the corner inwards anyway, and the corner sweep's margin covers the rest.
MITRE_SLACK_M = 0.1
#: A corner the corner planner cannot drive is cut by chords between points of the ring at most
#: this many `min_leg`s before and after it (room for a few drivable corners), every
#: TIP_CUT_STEP_M (m) and at each vertex; the nearest reach that has a cut wins (the search
#: grows with the cube of the points).
TIP_CUT_REACH_LEGS = (2.0, 3.0, 4.0)
TIP_CUT_STEP_M = 0.25
#: The corners a cut makes need this much more room than the corner table's least: a corner at
#: the table's edge is driven only just (the law may settle a metre off the leg after it).
TIP_CUT_ROOM_MARGIN = 1.2


def mitre_short_legs(ring: LineString, keep: Polygon, needs: TurnNeeds) -> LineString:
    """Replace short legs between two corners by one corner where the neighbouring legs meet.

    A field's sharp tips and small edges leave rings with legs of a few decimetres between two
    corners, which the corner planner cannot drive (and after which the law may not settle); a
    leg shorter than `min_leg` whose corners do not fit becomes the mitre point of the legs on
    either side, when that point stays inside `keep` and is no farther than `min_leg` from the leg.
    """
    pts = [(float(x), float(y)) for x, y in ring.coords[:-1]]
    if len(pts) < 4:
        return ring
    changed = True
    while changed and len(pts) > 3:
        changed = False
        n = len(pts)
        for i in range(n):
            a, b, c, d = pts[i - 1], pts[i], pts[(i + 1) % n], pts[(i + 2) % n]
            leg = math.dist(b, c)
            if leg >= needs.min_leg_m or misfits(needs, [a, b, c, d]) == 0:
                continue
            m = _intersect(a, b, c, d)
            if m is None or math.dist(m, b) > needs.min_leg_m:
                continue
            # The legs to the mitre point too: beside a bend of the boundary they cut nearer it
            # than the point itself.
            if not keep.contains(LineString([a, m, d])):
                continue
            pts[i] = m
            del pts[(i + 1) % n]
            changed = True
            break
    return LineString([*pts, pts[0]])


def cut_tips(ring: LineString, keep: Polygon, needs: TurnNeeds) -> LineString:
    """Cut each corner the corner planner cannot drive by a few chords across it.

    What mitring leaves are sharp tips: corners that turn by a lot within a metre or two of ring
    (a field's tip, a short boundary edge there), whose mitre point lies beyond the pass's offset.
    With no corner it can plan, the law hands over to its join, which may loop and swing the body
    out of the field. Chords between points of the ring near such a corner lie inside the ring
    where it turns towards the field, so the body is no nearer the boundary there (and they stay
    inside `keep`, MITRE_SLACK_M beyond the pass, where it turns away). Of the
    polylines through ring points (every TIP_CUT_STEP_M and each vertex, within a reach of
    TIP_CUT_REACH_LEGS · min_leg of the corner, the nearest reach first) whose chords stay inside
    `keep` and whose corners, and the ring corners next to them, are all drivable with
    TIP_CUT_ROOM_MARGIN to spare, the one cutting off the least area wins: that area is left to
    the implement's reach and the passes inside, so the cut follows the tip as closely as the
    vehicle can. A corner no such polyline fixes is left as it is.
    """
    key = (ring.wkb, keep.wkb, needs)
    got = _CUTS.get(key)
    if got is not None:
        return got
    fence = prep(keep)
    pts = [(float(x), float(y)) for x, y in ring.coords[:-1]]
    tried: set[XY] = set()
    while len(pts) > 3:
        n = len(pts)
        bad = [
            i
            for i in range(n)
            if pts[i] not in tried and not _drivable(needs, pts[i - 1], pts[i], pts[(i + 1) % n])
        ]
        if not bad:
            break
        cut = _least_cut(pts, bad[0], fence, needs)
        if cut is None:
            tried.add(pts[bad[0]])
        else:
            pts = cut
    out = LineString([*pts, pts[0]])
    if len(_CUTS) > 256:
        _CUTS.clear()
    _CUTS[key] = out
    return out


_CUTS: dict[tuple[bytes, bytes, TurnNeeds], LineString] = {}


def _drivable(needs: TurnNeeds, a: XY, b: XY, c: XY) -> bool:
    return misfits(needs, [a, b, c]) == 0


def _roomy(needs: TurnNeeds, a: XY, b: XY, c: XY) -> bool:
    """A corner a cut makes: drivable with TIP_CUT_ROOM_MARGIN to spare."""
    turn = turn_angle(a, b, c)
    room = 0.5 * min(math.dist(a, b), math.dist(b, c))
    return room >= TIP_CUT_ROOM_MARGIN * corner_room_m(needs, turn) - 1e-9


@dataclass(frozen=True, slots=True)
class _Node:
    """A point of the ring: a vertex (before = vertex - 1, after = vertex + 1) or a point on the
    leg from `before` to `after`; indices unrolled round vertex i (taken modulo n)."""

    xy: XY
    before: int
    after: int
    vertex: int | None


def _window(pts: list[XY], i: int, reach: float) -> list[_Node]:
    """Ring points within `reach` (m, along the ring) of vertex i, in ring order."""
    n = len(pts)
    sides: list[list[_Node]] = []
    for step in (-1, 1):
        side: list[_Node] = []
        done = 0.0
        j = i
        while done <= reach:
            k = j + step
            a, b = pts[j % n], pts[k % n]
            leg = math.dist(a, b)
            s = math.floor(done / TIP_CUT_STEP_M + 1.0) * TIP_CUT_STEP_M
            while s < done + leg and s <= reach:
                f = (s - done) / leg
                xy = (a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]))
                side.append(_Node(xy, min(j, k), max(j, k), None))
                s += TIP_CUT_STEP_M
            done += leg
            if done > reach or abs(k - i) > (n - 2) // 2:  # keep a vertex of the ring
                break
            side.append(_Node(b, k - 1, k + 1, k))
            j = k
        sides.append(side)
    return [*sides[0][::-1], _Node(pts[i], i - 1, i + 1, i), *sides[1]]


def _least_cut(
    pts: list[XY], i: int, fence: PreparedGeometry[Polygon], needs: TurnNeeds
) -> list[XY] | None:
    """The ring with the least-area drivable polyline across vertex i (see cut_tips), or None."""
    for legs in TIP_CUT_REACH_LEGS:
        cut = _least_cut_within(pts, i, fence, needs, legs * needs.min_leg_m)
        if cut is not None:
            return cut
    return None


def _least_cut_within(
    pts: list[XY], i: int, fence: PreparedGeometry[Polygon], needs: TurnNeeds, reach: float
) -> list[XY] | None:
    """_least_cut with ring points within `reach` of vertex i: a shortest-path search over
    pairs of consecutive points (a corner depends on both)."""
    n = len(pts)
    nodes = _window(pts, i, reach)
    m = len(nodes)
    mid = next(k for k, nd in enumerate(nodes) if nd.vertex == i)
    gap = MIN_WAYPOINT_GAP_M

    def at(j: int) -> XY:
        return pts[j % n]

    areas: dict[tuple[int, int], float] = {}

    def area(y: int, z: int) -> float:  # between the chord y-z and the ring
        got = areas.get((y, z))
        if got is None:
            a, b = nodes[y], nodes[z]
            first = a.vertex + 1 if a.vertex is not None else a.after
            last = b.vertex - 1 if b.vertex is not None else b.before
            got = abs(_area([a.xy, *(at(j) for j in range(first, last + 1)), b.xy]))
            areas[(y, z)] = got
        return got

    chord_ok: dict[tuple[int, int], bool] = {}

    def chord(y: int, z: int) -> bool:
        got = chord_ok.get((y, z))
        if got is None:
            a, b = nodes[y].xy, nodes[z].xy
            got = math.dist(a, b) >= gap and bool(fence.contains(LineString([a, b])))
            chord_ok[(y, z)] = got
        return got

    # State (x, y): the path's last two points, x = -1 for the ring point before the start. A
    # path from node a to node b keeps the ring up to a.before and from b.after on.
    cost: dict[tuple[int, int], float] = {}
    back: dict[tuple[int, int], tuple[int, int] | None] = {}
    for y in range(mid + 1):
        nd = nodes[y]
        if nd.vertex is None:
            u = nd.before
            if math.dist(at(u), nd.xy) < gap or not _roomy(needs, at(u - 1), at(u), nd.xy):
                continue
        cost[(-1, y)] = 0.0
        back[(-1, y)] = None
    best: tuple[float, tuple[int, int]] | None = None
    for y in range(m):
        for x in [x for x in range(-1, y) if (x, y) in cost]:
            c = cost[(x, y)]
            py = nodes[y].xy
            px = at(nodes[y].before) if x < 0 else nodes[x].xy
            if y >= mid and (x >= 0 or y > mid or nodes[y].vertex is None):
                v = nodes[y].after
                end_ok = _roomy(needs, px, py, at(v)) and (
                    nodes[y].vertex is not None
                    or (math.dist(py, at(v)) >= gap and _roomy(needs, py, at(v), at(v + 1)))
                )
                if end_ok and (best is None or c < best[0]):
                    best = (c, (x, y))
            for z in range(y + 1, m):
                nc = c + area(y, z)
                if (best is not None and nc >= best[0]) or nc >= cost.get((y, z), math.inf):
                    continue
                if chord(y, z) and _roomy(needs, px, py, nodes[z].xy):
                    cost[(y, z)] = nc
                    back[(y, z)] = (x, y)
    if best is None:
        return None
    path: list[int] = []
    state: tuple[int, int] | None = best[1]
    while state is not None:
        path.append(state[1])
        state = back[state]
    path.reverse()
    start, end = nodes[path[0]], nodes[path[-1]]
    kept = [at(end.after + j) for j in range((start.before - end.after) % n + 1)]
    return [*kept, *(nodes[k].xy for k in path)]


def _area(poly: list[XY]) -> float:
    """Signed area (shoelace) of a closed polygon given by its vertices."""
    return 0.5 * sum(
        a[0] * b[1] - b[0] * a[1] for a, b in zip(poly, [*poly[1:], poly[0]], strict=True)
    )


def _intersect(a: XY, b: XY, c: XY, d: XY) -> XY | None:
    """Where line a-b meets line c-d (None if they are nearly parallel)."""
    rx, ry = b[0] - a[0], b[1] - a[1]
    sx, sy = d[0] - c[0], d[1] - c[1]
    den = rx * sy - ry * sx
    if abs(den) < 1e-9 * math.hypot(rx, ry) * math.hypot(sx, sy):
        return None
    t = ((c[0] - a[0]) * sy - (c[1] - a[1]) * sx) / den
    return (a[0] + t * rx, a[1] + t * ry)


def ring_points(
    ring: LineString,
    start: XY,
    extra_m: float,
    step_back: bool,
    min_tail_m: float = 0.0,
    needs: TurnNeeds | None = None,
) -> list[XY]:
    """A closed ring as waypoints from its point nearest `start`, once round plus extra_m.

    The last leg after a vertex is at least `min_tail_m` long and, given `needs`, long enough
    for that vertex's corner (else the ring runs on further, or stops at the vertex)."""
    coords = [(float(x), float(y)) for x, y in ring.coords]
    if step_back:
        coords = coords[::-1]
    line = LineString(coords)
    length = line.length
    s0 = line.project(Point(start))
    # Vertices' arc positions, unrolled over a lap and a bit.
    cum = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(np.asarray(coords), axis=0).T))])
    out: list[XY] = []
    p0 = line.interpolate(s0)
    out.append((p0.x, p0.y))
    end = s0 + length + extra_m
    # No short last leg after a corner: a corner needs half its legs (turns.py).
    vertex = [float(c) + lap for lap in (0.0, length) for c in cum[1:]]
    before = max((v for v in vertex if v <= end), default=end)
    after = min((v for v in vertex if v > end), default=math.inf)
    if needs is not None and before < end:
        # The corner at that vertex takes up to half the tail (turns.corner_room_m).
        kb = vertex.index(before)
        n_legs = len(coords) - 1
        at = coords[kb % n_legs + 1]
        came = coords[kb % n_legs]
        goes = coords[(kb + 1) % n_legs + 1]
        turn = turn_angle(came, at, goes)
        min_tail_m = max(min_tail_m, 2.0 * corner_room_m(needs, turn))
    if end - before < min_tail_m:
        end = min(before + min_tail_m, after - 1e-3) if after - before > min_tail_m else before
    lap = 0.0
    while True:
        for s, c in zip(cum[1:], coords[1:], strict=True):
            pos = s + lap
            if pos <= s0:
                continue
            if pos >= end:
                pe = line.interpolate(end - lap if end - lap <= length else length)
                out.append((pe.x, pe.y))
                return out
            out.append(c)
        lap += length


_RingSamples = tuple[
    np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray
]
_SAMPLES: dict[bytes, _RingSamples] = {}


def ring_samples(ring: LineString) -> _RingSamples:
    """Candidate entries every 0.5 m round a ring: points, the ring's direction of travel just
    after each, either way (not across a vertex behind), the room to the next vertex either way
    and how far the ring turns there (rad). Memoised by geometry (a plan asks again for every
    ring it has not yet run)."""
    key = ring.wkb
    got = _SAMPLES.get(key)
    if got is not None:
        return got
    length = ring.length
    n = max(8, int(length / 0.5))
    s = np.linspace(0.0, length, n, endpoint=False)
    pts = shapely.get_coordinates(shapely.line_interpolate_point(ring, s))
    ahead = shapely.get_coordinates(shapely.line_interpolate_point(ring, (s + 0.05) % length))
    behind = shapely.get_coordinates(shapely.line_interpolate_point(ring, (s - 0.05) % length))
    verts = np.asarray([ring.project(Point(c)) for c in ring.coords[:-1]] + [length])
    k = np.searchsorted(verts, s, side="right")
    gap_fwd = verts[np.minimum(k, len(verts) - 1)] - s
    gap_back = s - verts[np.maximum(k - 1, 0)]
    xy = np.asarray(ring.coords[:-1])
    heading = np.arctan2(*(np.roll(xy, -1, axis=0) - xy).T[::-1])  # leg m: vertex m -> m + 1
    d_h = heading - np.roll(heading, 1)
    turn = np.abs(np.arctan2(np.sin(d_h), np.cos(d_h)))  # at vertex m
    nv = len(xy)
    turn_fwd = turn[np.minimum(k, nv) % nv]
    turn_back = turn[np.maximum(k - 1, 0) % nv]
    got = (pts, ahead, behind, gap_fwd, gap_back, turn_fwd, turn_back)
    if len(_SAMPLES) > 256:
        _SAMPLES.clear()
    _SAMPLES[key] = got
    return got


def ring_entry(
    ring: LineString, b: RouteBuilder, needs: TurnNeeds
) -> tuple[float, XY, bool] | None:
    """Where to join a ring from here: (cost, entry point, run it backwards), or None.

    The transit from here should turn by at most 90° at both ends (a sharper turn would leave the
    row early and skip its end), be at least `min_leg` long, leave `min_leg` before the ring's
    next vertex (and room for that vertex's corner), and both its corners should be drivable by
    the corner planner. Cost: the transit's length plus 2 m per radian turned plus PENALTY_M per
    rule broken; candidates every 0.5 m along the ring.
    """
    here = b.here
    min_leg = needs.min_leg_m
    prev = b.points[-2] if len(b.points) >= 2 else None
    ux, uy = (here[0] - prev[0], here[1] - prev[1]) if prev is not None else (0.0, 0.0)
    last_leg = math.hypot(ux, uy)
    pts, ahead, behind, gap_fwd, gap_back, turn_fwd, turn_back = ring_samples(ring)
    n = len(pts)
    t = pts - np.asarray(here)
    d = np.hypot(t[:, 0], t[:, 1])
    with np.errstate(invalid="ignore", divide="ignore"):
        if prev is not None:
            cos1 = (t[:, 0] * ux + t[:, 1] * uy) / (d * last_leg)
            turn1 = np.arccos(np.clip(cos1, -1.0, 1.0))
        else:
            turn1 = np.zeros(n)
        cos2 = {}
        for back, q in ((False, ahead), (True, behind)):
            r = q - pts
            rl = np.hypot(r[:, 0], r[:, 1])
            cos2[back] = (t[:, 0] * r[:, 0] + t[:, 1] * r[:, 1]) / (d * rl)
    best: tuple[float, XY, bool] | None = None
    for back in (False, True):
        turn2 = np.arccos(np.clip(cos2[back], -1.0, 1.0))
        gap = gap_back if back else gap_fwd
        # The ring's next corner takes up to half of what is left of the leg entered.
        need_next = 2.0 * corner_room_array(needs, turn_back if back else turn_fwd)
        room1 = 0.5 * np.minimum(d, last_leg)
        room2 = 0.5 * np.minimum(d, gap)
        # Soft rules, so some entry is always chosen: each broken one costs PENALTY_M.
        broken = (
            (d < min_leg).astype(int)
            + (gap < np.maximum(min_leg, need_next - 1e-9))
            + (turn1 > math.pi / 2 + 1e-6)
            + (turn2 > math.pi / 2 + 1e-6)
            + (room1 < corner_room_array(needs, turn1) - 1e-9)
            + (room2 < corner_room_array(needs, turn2) - 1e-9)
        )
        cost = d + 2.0 * (turn1 + turn2) + PENALTY_M * broken
        cost = np.where(np.isfinite(cost), cost, np.inf)
        j = int(np.argmin(cost))
        if np.isfinite(cost[j]) and (best is None or cost[j] < best[0]):
            best = (float(cost[j]), (float(pts[j, 0]), float(pts[j, 1])), back)
    return best


def run_headlands(
    field: Polygon,
    d0: float,
    w: float,
    passes: int,
    seam: float,
    b: RouteBuilder,
    space: TransitSpace,
    needs: TurnNeeds,
    problems: list[str],
) -> list[tuple[XY, ...]]:
    """Append every headland pass (pass k at d0 + k·W from the boundary) to the route, each ring
    run once round plus `seam`; returns the rings as run. Transits that leave the inside are
    reported in `problems`."""
    # Every ring (each pass's exterior and its rings round the holes), next the one with the
    # cheapest drivable entry from here.
    rings: list[tuple[XY, ...]] = []
    todo: list[LineString] = []
    for kpass in range(passes - 1, -1, -1):
        offset = d0 + kpass * w
        q = field.buffer(-offset, quad_segs=2)
        # Neither the simplified ring nor a mitre point or a tip cut comes nearer the boundary
        # than the body's half width and the tracking margin (the first pass may run at just
        # that, where the implement's edge meets the boundary).
        clear = needs.body_half_width_m + TRACKING_MARGIN_M
        tolerance = min(RING_SIMPLIFY_M, max(offset - clear, 0.0))
        keep = field.buffer(-max(offset - MITRE_SLACK_M, clear), quad_segs=2)
        for g in getattr(q, "geoms", [q]):
            if isinstance(g, Polygon) and not g.is_empty:
                for r in [g.exterior, *g.interiors]:
                    simple = LineString(r.coords).simplify(tolerance)
                    ok = isinstance(simple, LineString) and len(simple.coords) >= 4
                    ring = simple if isinstance(simple, LineString) and ok else LineString(r.coords)
                    todo.append(cut_tips(mitre_short_legs(ring, keep, needs), keep, needs))
    last: tuple[LineString, XY, bool, int] | None = None  # the ring just run, for extending

    def best_entry() -> tuple[float, int, XY, bool] | None:
        found = [
            (e[0], i, e[1], e[2]) for i, r in enumerate(todo) if (e := ring_entry(r, b, needs))
        ]
        return min(found, key=lambda f: (f[0], f[1])) if found else None

    while todo:
        entry = best_entry()
        if entry is not None and entry[0] >= PENALTY_M and last is not None and last[3] > 0:
            # Every entry breaks a rule from where the last ring ends: run that ring on further
            # (its seam overlap grows) until one does not, up to one more edge's worth.
            ring0, start0, back0, count = last
            kept_p, kept_k = list(b.points), list(b.kinds)
            for extra in np.arange(2.0, 30.0, 2.0):
                b.points, b.kinds = kept_p[:-count], kept_k[:-count]
                run_on = ring_points(ring0, start0, seam + extra, back0, needs.min_leg_m, needs)
                for p in run_on[1:]:
                    b.to(p, HEADLAND)
                e2 = best_entry()
                if e2 is not None and e2[0] < PENALTY_M:
                    entry = e2
                    break
            else:
                b.points, b.kinds = kept_p, kept_k
        if entry is not None:
            _, i, start, back = entry
            ring = todo.pop(i)
        else:
            ring = todo.pop(0)
            start, back = (float(ring.coords[0][0]), float(ring.coords[0][1])), False
        path = space.path(b.here, start)
        if len(path) > 1:
            # The entry was judged for a straight transit, but this one goes round something:
            # enter the ring afresh from the path's last turn, which it actually arrives from.
            via = RouteBuilder()
            via.points = [b.here, *path[:-1]]
            again = ring_entry(ring, via, needs)
            if again is not None and space.clear(path[-2], again[1]):
                _, start, back = again
                path = [*path[:-1], start]
        pts = ring_points(ring, start, seam, back, needs.min_leg_m, needs)
        rings.append(tuple(pts))
        for p in [*path[:-1], pts[0]]:
            if not space.clear(b.here, p):
                problems.append("transit")
            b.to(p, TRANSIT)
        n_before = len(b.points)
        for p in pts[1:]:
            b.to(p, HEADLAND)
        last = (ring, pts[0], back, len(b.points) - n_before)
    return rings
