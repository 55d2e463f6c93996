"""Headland passes: rings inside the boundary, the order they are run in and where each is
entered, so that every transit onto a ring turns gently and its corners are drivable."""

from __future__ import annotations

import math

import numpy as np
import shapely
from shapely.geometry import LineString, Point, Polygon

from altar.field.space import HEADLAND, TRANSIT, XY, RouteBuilder, TransitSpace, misfits
from altar.field.turns import TurnNeeds, corner_room_array

#: Headland rings drop vertices while the ring moves less than this (m): a boundary's many small
#: vertices make many short legs with corners the law cannot plan. Well within the corner
#: sweep's tracking margin (turns.TRACKING_MARGIN_M).
RING_SIMPLIFY_M = 0.05
#: Cost (m) of each rule a ring entry breaks (see ring_entry).
PENALTY_M = 1000.0
#: A mitred corner may come this much nearer the boundary than its pass (m): the vehicle cuts
#: the corner inwards anyway, and the corner sweep's margin covers the rest.
MITRE_SLACK_M = 0.1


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
            if m is None or math.dist(m, b) > needs.min_leg_m or not keep.contains(Point(m)):
                continue
            pts[i] = m
            del pts[(i + 1) % n]
            changed = True
            break
    return LineString([*pts, pts[0]])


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
    ring: LineString, start: XY, extra_m: float, step_back: bool, min_tail_m: float = 0.0
) -> list[XY]:
    """A closed ring as waypoints from its point nearest `start`, once round plus extra_m."""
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


_RingSamples = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]
_SAMPLES: dict[bytes, _RingSamples] = {}


def ring_samples(ring: LineString) -> _RingSamples:
    """Candidate entries every 0.5 m round a ring: points, the ring's direction of travel just
    after each, either way (not across a vertex behind), and the room to the next vertex either
    way. Memoised by geometry (a plan asks again for every ring it has not yet run)."""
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
    got = (pts, ahead, behind, gap_fwd, gap_back)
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
    next vertex, and both its corners should be drivable by the corner planner. Cost: the
    transit's length plus 2 m per radian turned plus PENALTY_M per rule broken; candidates every
    0.5 m along the ring.
    """
    here = b.here
    min_leg = needs.min_leg_m
    prev = b.points[-2] if len(b.points) >= 2 else None
    ux, uy = (here[0] - prev[0], here[1] - prev[1]) if prev is not None else (0.0, 0.0)
    last_leg = math.hypot(ux, uy)
    pts, ahead, behind, gap_fwd, gap_back = ring_samples(ring)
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
        room1 = 0.5 * np.minimum(d, last_leg)
        room2 = 0.5 * np.minimum(d, gap)
        # Soft rules, so some entry is always chosen: each broken one costs PENALTY_M.
        broken = (
            (d < min_leg).astype(int)
            + (gap < min_leg)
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
        q = field.buffer(-(d0 + kpass * w), quad_segs=2)
        for g in getattr(q, "geoms", [q]):
            if isinstance(g, Polygon) and not g.is_empty:
                for r in [g.exterior, *g.interiors]:
                    simple = LineString(r.coords).simplify(RING_SIMPLIFY_M)
                    ok = isinstance(simple, LineString) and len(simple.coords) >= 4
                    ring = simple if isinstance(simple, LineString) and ok else LineString(r.coords)
                    keep = field.buffer(-(d0 + kpass * w) + MITRE_SLACK_M, quad_segs=2)
                    todo.append(mitre_short_legs(ring, keep, needs))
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
                for p in ring_points(ring0, start0, seam + extra, back0, needs.min_leg_m)[1:]:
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
        pts = ring_points(ring, start, seam, back, needs.min_leg_m)
        rings.append(tuple(pts))
        for p in space.path(b.here, pts[0]):
            if not space.clear(b.here, p):
                problems.append("transit")
            b.to(p, TRANSIT)
        n_before = len(b.points)
        for p in pts[1:]:
            b.to(p, HEADLAND)
        last = (ring, pts[0], back, len(b.points) - n_before)
    return rings
