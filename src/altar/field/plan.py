"""Coverage planning of one field polygon (local metres): headland passes, rows, turns, a route.

The construction, after Fields2Cover's stages (headlands → swaths at the best angle → route order
→ turns), with this project's vehicle and corner planner:
1. Headland passes are rings inside the boundary: pass k's centre line is the boundary offset
   inwards by d0 + k·W, where d0 = max(W/2, the body's sweep in a corner) keeps the first pass's
   body inside the boundary (turns.py). Holes (obstacles) get their rings too.
2. The area inside the headlands (the boundary offset by d0 + (N-1)·W + W/2) is cut by parallel
   lines W apart at the row angle; concave fields and holes split a line into several rows.
   Rows are grouped into cells: consecutive lines with the same number of overlapping pieces.
3. In each cell the rows are visited in the pattern's order (order.py); every row's waypoints lie
   `overrun` beyond the worked area (turns.py) so the vehicle is still on the row, working, when
   its implement crosses the headland's inner edge. A turn is the row's end, a headland leg and
   the next row's start: the leg is square to the rows where it fits in the headland, else it
   joins the two row ends directly.
4. After the rows, the headland passes from the innermost outwards, each ring closed and run on a
   little past its start so its seam is covered. Cells, rings and the legs between them are joined
   by transits (straight if they stay inside, else a shortest path along the field's vertices).
Every turn and transit is checked to keep the body's reach inside the boundary and off the holes.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass

import numpy as np
import shapely
from shapely import affinity
from shapely.geometry import LineString, MultiLineString, Point, Polygon
from shapely.prepared import prep

from altar.field.order import parse_pattern, pattern_name, row_order
from altar.field.turns import TurnNeeds, corner_fits, corner_room_array, turn_needs
from altar.planning.route import RouteParams
from altar.vehicle.params import VehicleParams

XY = tuple[float, float]

ROW = "row"
TURN = "turn"
HEADLAND = "headland"
TRANSIT = "transit"
#: Segment kinds during which the implement works.
WORKING_KINDS = frozenset({ROW, HEADLAND})

#: Candidate row angles for --angle auto: every degree, plus the long edges' directions.
AUTO_STEP_DEG = 1.0
#: Pieces of a row shorter than this are not worth a turn (m).
MIN_ROW_M = 1.0
#: Waypoints closer than this to the previous one are dropped (the route merges below 0.1 m).
MIN_WAYPOINT_GAP_M = 0.15
MAX_HEADLAND_PASSES = 12
#: Headland rings drop vertices while the ring moves less than this (m): a boundary's many small
#: vertices make many short legs with corners the law cannot plan. Well within the corner
#: sweep's tracking margin (turns.TRACKING_MARGIN_M).
RING_SIMPLIFY_M = 0.05
#: Cost (m) of each rule a ring entry breaks (see _ring_entry).
PENALTY_M = 1000.0


class PlanError(ValueError):
    """A field that cannot be planned as asked: the message says why and what to change."""


@dataclass(frozen=True, slots=True)
class PlanRequest:
    width_m: float
    #: None = the fewest passes whose turns fit inside the boundary.
    headland_passes: int | None = None
    #: Row direction, degrees clockwise from true north in [0, 180); None = auto (fewest turns).
    angle_deg: float | None = None
    pattern: str = "auto"
    start_xy: XY | None = None
    max_waypoints: int = RouteParams().capacity
    max_waypoint_distance_m: float = math.inf

    def __post_init__(self) -> None:
        if not (math.isfinite(self.width_m) and self.width_m > 0.0):
            raise PlanError(f"width {self.width_m!r} m must be a positive number")
        if self.headland_passes is not None and not self.headland_passes >= 0:
            raise PlanError(f"headland passes {self.headland_passes!r} must be ≥ 0")
        if self.angle_deg is not None and not math.isfinite(self.angle_deg):
            raise PlanError(f"angle {self.angle_deg!r} is not a number")
        try:
            parse_pattern(self.pattern)
        except ValueError as e:
            raise PlanError(str(e)) from None


@dataclass(frozen=True, slots=True)
class FieldPlan:
    """A planned route over a field, in the field's local frame (m)."""

    waypoints: tuple[XY, ...]
    #: One kind per segment (waypoint i → i+1): row, turn, headland, transit.
    kinds: tuple[str, ...]
    rows: tuple[tuple[XY, XY], ...]
    headlands: tuple[tuple[XY, ...], ...]
    field: Polygon
    inner: Polygon
    width_m: float
    headland_passes: int
    angle_deg: float
    pattern: str
    #: Turns whose leg is shorter than the corner planner needs (cells too narrow for the pattern).
    tight_turns: int

    @property
    def field_m2(self) -> float:
        return float(self.field.area)

    @property
    def distance_m(self) -> float:
        w = self.waypoints
        return sum(math.dist(w[i], w[i + 1]) for i in range(len(w) - 1))

    def is_working(self, segment: int) -> bool:
        return 0 <= segment < len(self.kinds) and self.kinds[segment] in WORKING_KINDS


# --- row angle ------------------------------------------------------------------------------------
def _math_dir(angle_deg: float) -> float:
    """Compass bearing of the rows → direction in radians CCW from east."""
    return math.radians(90.0 - angle_deg)


def _row_offsets(ymin: float, ymax: float, width: float) -> np.ndarray:
    """Centre lines W apart covering [ymin, ymax], centred so the overhang is equal both sides."""
    h = ymax - ymin
    # A millimetre of slack: a field a hair wider than n rows gets n rows, not n + 1 lying on
    # its edges.
    n = max(1, math.ceil((h - 1e-3) / width))
    first = ymin + (h - n * width) / 2.0 + width / 2.0
    return first + width * np.arange(n)


def _rings_xy(poly: Polygon) -> list[np.ndarray]:
    return [np.asarray(poly.exterior.coords)] + [np.asarray(r.coords) for r in poly.interiors]


def count_rows(inner: Polygon, angle_deg: float, width: float) -> int:
    """Number of row pieces at this angle: half the boundary crossings of every row line."""
    phi = _math_dir(angle_deg)
    c, s = math.cos(phi), math.sin(phi)
    rings = _rings_xy(inner)
    ys_all = [-s * r[:, 0] + c * r[:, 1] for r in rings]
    lo = min(float(y.min()) for y in ys_all)
    hi = max(float(y.max()) for y in ys_all)
    lines = _row_offsets(lo, hi, width)
    crossings = 0
    for y in ys_all:
        a, b = np.minimum(y[:-1], y[1:]), np.maximum(y[:-1], y[1:])
        crossings += int(np.sum(np.searchsorted(lines, b) - np.searchsorted(lines, a)))
    return crossings // 2


def auto_angle(inner: Polygon, width: float) -> float:
    """The row angle with the fewest rows (hence turns); ties go to a long edge's direction, then
    to the smaller angle. Objective documented in docs/field.md."""
    candidates = {round(a * AUTO_STEP_DEG, 6) for a in range(int(180 / AUTO_STEP_DEG))}
    edge_dirs: list[float] = []
    for ring in _rings_xy(inner):
        d = np.diff(ring, axis=0)
        lengths = np.hypot(d[:, 0], d[:, 1])
        for (dx, dy), length in zip(d, lengths, strict=True):
            if length >= max(5.0, 4 * width):
                a = (90.0 - math.degrees(math.atan2(dy, dx))) % 180.0
                edge_dirs.append(round(a, 6))
    candidates |= set(edge_dirs)
    best: tuple[int, int, float] | None = None
    for a in sorted(candidates):
        key = (count_rows(inner, a, width), 0 if a in edge_dirs else 1, a)
        if best is None or key < best:
            best = key
    assert best is not None
    return best[2] % 180.0


# --- rows and cells -------------------------------------------------------------------------------
@dataclass(slots=True)
class _Row:
    index: int  # line index across the field
    y: float  # rotated frame
    x0: float
    x1: float


def _rows_rotated(inner: Polygon, phi: float, width: float) -> tuple[list[list[_Row]], Polygon]:
    rot = affinity.rotate(inner, -phi, origin=(0.0, 0.0), use_radians=True)
    xmin, ymin, xmax, ymax = rot.bounds
    ys = _row_offsets(ymin, ymax, width)
    lines = MultiLineString([[(xmin - 1.0, y), (xmax + 1.0, y)] for y in ys])
    cut = rot.intersection(lines)
    by_line: list[list[_Row]] = [[] for _ in ys]
    for g in getattr(cut, "geoms", [cut]):
        if not isinstance(g, LineString) or g.is_empty or g.length < MIN_ROW_M:
            continue
        (ax, ay), (bx, _) = g.coords[0], g.coords[-1]
        k = round((ay - ys[0]) / width)
        k = min(max(k, 0), len(ys) - 1)
        by_line[k].append(_Row(k, float(ys[k]), min(ax, bx), max(ax, bx)))
    for r in by_line:
        r.sort(key=lambda row: row.x0)
    return by_line, rot


def _cells(by_line: list[list[_Row]]) -> list[list[_Row]]:
    """Boustrophedon-style decomposition: a cell continues while every piece overlaps the one
    before it one-to-one."""
    cells: list[list[_Row]] = []
    open_: list[list[_Row]] = []
    for rows in by_line:
        if not rows:
            open_ = []
            continue
        same = len(rows) == len(open_) and all(
            min(r.x1, c[-1].x1) - max(r.x0, c[-1].x0) > 0.0
            for r, c in zip(rows, open_, strict=True)
        )
        if same:
            for r, c in zip(rows, open_, strict=True):
                c.append(r)
        else:
            open_ = [[r] for r in rows]
            cells += open_
    return cells


# --- route building -------------------------------------------------------------------------------
class _Builder:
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


class _Space:
    """Where the body's centre may go, with a path finder for transits."""

    def __init__(self, field: Polygon, reach: float, half_width: float) -> None:
        self.reach = reach
        self.field = prep(field)
        # Transits run straight between passes: the body's half width is their clearance.
        self.safe = field.buffer(-half_width * 0.999, quad_segs=4)
        self._safe_p = prep(self.safe.buffer(1e-6))
        nodes: list[XY] = []
        for g in getattr(self.safe, "geoms", [self.safe]):
            if isinstance(g, Polygon) and not g.is_empty:
                simple = g.simplify(0.2)
                for ring in _rings_xy(simple if isinstance(simple, Polygon) else g):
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


def _ring_points(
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


def _plan_with(
    field: Polygon, req: PlanRequest, vehicle: VehicleParams, needs: TurnNeeds, passes: int
) -> tuple[FieldPlan | None, str]:
    w = req.width_m
    d0 = max(w / 2.0, needs.corner_sweep_m)
    depth = d0 + (passes - 1) * w + w / 2.0 if passes > 0 else d0 - w / 2.0
    inner = field.buffer(-depth, quad_segs=4) if depth > 0 else field
    if inner.is_empty or inner.area < w * MIN_ROW_M:
        return None, (
            f"the field is too small for one row at width {w:g} m inside {passes} headland "
            f"pass(es) ({field.area:.0f} m²)"
        )
    inner_poly = (
        inner
        if isinstance(inner, Polygon)
        else max(getattr(inner, "geoms", [inner]), key=lambda g: g.area)
    )
    angle = auto_angle(inner_poly, w) if req.angle_deg is None else req.angle_deg % 180.0
    phi = _math_dir(angle)
    pieces: list[list[_Row]] = []
    for g in getattr(inner, "geoms", [inner]):
        if isinstance(g, Polygon) and not g.is_empty:
            by_line, _ = _rows_rotated(g, phi, w)
            pieces += _cells(by_line)
    if not pieces:
        return None, f"no row of at least {MIN_ROW_M:g} m fits at width {w:g} m"

    kind, k = parse_pattern(req.pattern)
    if kind == "auto":
        k = max(1, math.ceil(needs.min_leg_m / w - 1e-9))
        kind = "boustrophedon" if k == 1 else "skip"
    elif k * w < needs.min_leg_m - 1e-9:
        k_fit = math.ceil(needs.min_leg_m / w - 1e-9)
        return None, (
            f"pattern {req.pattern} turns {k * w:g} m across, but the corner planner needs "
            f"{needs.min_leg_m:g} m for this vehicle (r.3: no spin turns); use --pattern "
            f"{pattern_name('skip', k_fit)} or a wider implement"
        )
    space = _Space(field, needs.body_reach_m, needs.body_half_width_m)
    c, s = math.cos(phi), math.sin(phi)

    def world(x: float, y: float) -> XY:
        return (c * x - s * y, s * x + c * y)

    e = needs.overrun_m
    b = _Builder()
    tight = 0
    problems: list[str] = []
    remaining = list(range(len(pieces)))
    here: XY = req.start_xy if req.start_xy is not None else (0.0, 0.0)
    first = True
    while remaining:
        # Next cell: the one whose possible first row start is nearest.
        best: tuple[float, int, bool, bool] | None = None
        for ci in remaining:
            cell = pieces[ci]
            order = row_order(len(cell), kind, k) or list(range(len(cell)))
            for rev in (False, True):
                r = cell[order[0] if not rev else order[-1]]
                for plus in (True, False):
                    sx = r.x0 - e if plus else r.x1 + e
                    d = math.dist(here, world(sx, r.y))
                    if best is None or d < best[0]:
                        best = (d, ci, rev, plus)
        assert best is not None
        _, ci, rev, plus = best
        remaining.remove(ci)
        cell = pieces[ci]
        maybe = row_order(len(cell), kind, k)
        if maybe is None:
            maybe = list(range(len(cell)))
        order = maybe[::-1] if rev else maybe
        prev: _Row | None = None
        fwd = plus  # direction of the current row: True = towards the rows' +x end
        for ri in order:
            r = cell[ri]
            if prev is None:
                start = world(r.x0 - e, r.y) if fwd else world(r.x1 + e, r.y)
                if first:
                    b.start(start)
                    first = False
                else:
                    into = world(1.0, 0.0) if fwd else world(-1.0, 0.0)
                    for p in _cell_transit(space, b, start, into, needs):
                        if not space.clear(b.here, p):
                            problems.append("transit")
                        b.to(p, TRANSIT)
            else:
                # Turn at the end the previous row finished on.
                if fwd:
                    xe = max(prev.x1, r.x1) + e
                    direct = [world(prev.x1 + e, prev.y), world(r.x1 + e, r.y)]
                else:
                    xe = min(prev.x0, r.x0) - e
                    direct = [world(prev.x0 - e, prev.y), world(r.x0 - e, r.y)]
                square = [world(xe, prev.y), world(xe, r.y)]
                legs = square if _turn_inside(space, square) else direct
                if not _turn_inside(space, legs):
                    problems.append("turn")
                if abs(r.y - prev.y) < needs.min_leg_m - 1e-6:
                    tight += 1
                b.to(legs[0], ROW)
                b.to(legs[1], TURN)
                fwd = not fwd
            prev = r
        assert prev is not None
        b.to(world(prev.x1 + e, prev.y) if fwd else world(prev.x0 - e, prev.y), ROW)
        here = b.here

    # Headland passes: every ring (each pass's exterior and its rings round the holes), next the
    # one with the cheapest drivable entry from here, innermost first on a tie.
    rings: list[tuple[XY, ...]] = []
    seam = e + w
    todo: list[LineString] = []
    for kpass in range(passes - 1, -1, -1):
        q = field.buffer(-(d0 + kpass * w), quad_segs=2)
        for g in getattr(q, "geoms", [q]):
            if isinstance(g, Polygon) and not g.is_empty:
                for r in [g.exterior, *g.interiors]:
                    simple = LineString(r.coords).simplify(RING_SIMPLIFY_M)
                    ok = isinstance(simple, LineString) and len(simple.coords) >= 4
                    todo.append(
                        simple if isinstance(simple, LineString) and ok else LineString(r.coords)
                    )
    last: tuple[LineString, XY, bool, int] | None = None  # the ring just run, for extending

    def best_entry() -> tuple[float, int, XY, bool] | None:
        found = [
            (e[0], i, e[1], e[2]) for i, r in enumerate(todo) if (e := _ring_entry(r, b, needs))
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
                for p in _ring_points(ring0, start0, seam + extra, back0, needs.min_leg_m)[1:]:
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
        pts = _ring_points(ring, start, seam, back, needs.min_leg_m)
        rings.append(tuple(pts))
        for p in space.path(b.here, pts[0]):
            if not space.clear(b.here, p):
                problems.append("transit")
            b.to(p, TRANSIT)
        n_before = len(b.points)
        for p in pts[1:]:
            b.to(p, HEADLAND)
        last = (ring, pts[0], back, len(b.points) - n_before)
    if problems:
        n_turn = problems.count("turn")
        n_transit = problems.count("transit")
        return None, (
            f"{n_turn} turn(s) and {n_transit} transit(s) would take the body outside the "
            f"boundary with {passes} headland pass(es)"
        )
    rows_out: list[tuple[XY, XY]] = []
    for cell in pieces:
        for r in cell:
            rows_out.append((world(r.x0, r.y), world(r.x1, r.y)))
    plan = FieldPlan(
        waypoints=tuple(b.points),
        kinds=tuple(b.kinds),
        rows=tuple(rows_out),
        headlands=tuple(rings),
        field=field,
        inner=inner_poly,
        width_m=w,
        headland_passes=passes,
        angle_deg=angle,
        pattern=pattern_name(kind, k),
        tight_turns=tight,
    )
    return plan, ""


def misfits(needs: TurnNeeds, points: list[XY]) -> int:
    """How many interior corners of a polyline the corner planner cannot drive (each may take
    half of its shorter leg)."""
    bad = 0
    for a, b, c in zip(points, points[1:], points[2:], strict=False):
        h1 = math.atan2(b[1] - a[1], b[0] - a[0])
        h2 = math.atan2(c[1] - b[1], c[0] - b[0])
        turn = math.atan2(math.sin(h2 - h1), math.cos(h2 - h1))
        if not corner_fits(needs, turn, 0.5 * min(math.dist(a, b), math.dist(b, c))):
            bad += 1
    return bad


def _cell_transit(space: _Space, b: _Builder, start: XY, into: XY, needs: TurnNeeds) -> list[XY]:
    """Points from the end of one cell's last row to the next cell's first row start.

    Leaving a row at more than 90° would end its work early (the change-segment distance grows
    as the turn sharpens), so where there is room the transit first steps off the row, square,
    towards the target, and arrives the same way: a step square to the new row, then its start.
    Of the candidates (steps of 1, 1.5 and 2 legs, either side, and the plain shortest inside
    path) the one with the fewest corners the corner planner cannot drive wins, then the
    shortest.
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

    def score(pts: list[XY]) -> tuple[int, float]:
        full = [prev, here, *pts, after]
        length = sum(math.dist(a, c) for a, c in zip([here, *pts], pts, strict=False))
        return misfits(needs, full), length

    best = direct
    best_key = score(direct)
    for step in (leg, 1.5 * leg, 2.0 * leg):
        if best_key[0] == 0:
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


def _angle(ax: float, ay: float, bx: float, by: float) -> float:
    return abs(math.atan2(ax * by - ay * bx, ax * bx + ay * by))


_RingSamples = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]
_SAMPLES: dict[bytes, _RingSamples] = {}


def _ring_samples(ring: LineString) -> _RingSamples:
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


def _ring_entry(ring: LineString, b: _Builder, needs: TurnNeeds) -> tuple[float, XY, bool] | None:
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
    pts, ahead, behind, gap_fwd, gap_back = _ring_samples(ring)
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


def _turn_inside(space: _Space, legs: list[XY]) -> bool:
    return bool(space.field.contains(LineString(legs).buffer(space.reach, quad_segs=4)))


def min_headland_passes(req: PlanRequest, needs: TurnNeeds) -> int:
    """Fewest passes whose headland is deep enough for a square turn (overrun + body reach)."""
    w = req.width_m
    d0 = max(w / 2.0, needs.corner_sweep_m)
    depth_needed = needs.overrun_m + needs.body_reach_m
    return max(1, math.ceil((depth_needed - d0 - w / 2.0) / w - 1e-9) + 1)


def plan_field(field: Polygon, req: PlanRequest, vehicle: VehicleParams) -> FieldPlan:
    """Plan a field polygon (local metres, holes = obstacles). Raises PlanError with the reason."""
    needs = turn_needs(vehicle)
    if req.headland_passes is not None:
        tries = [req.headland_passes]
    else:
        n0 = min_headland_passes(req, needs)
        tries = list(range(n0, min(n0 + 4, MAX_HEADLAND_PASSES) + 1))
    reason = ""
    for n in tries:
        plan, reason = _plan_with(field, req, vehicle, needs, n)
        if plan is not None:
            _check_limits(plan, req)
            return plan
        if "too small" in reason or "pattern" in reason:
            break
    hint = (
        f"; try --headland-passes {min_headland_passes(req, needs)} or more"
        if req.headland_passes is not None and "outside" in reason
        else ""
    )
    raise PlanError(reason + hint)


def _check_limits(plan: FieldPlan, req: PlanRequest) -> None:
    n = len(plan.waypoints)
    if n > req.max_waypoints:
        raise PlanError(
            f"the route has {n} waypoints, more than the robot's {req.max_waypoints} "
            "(waypoint list capacity); split the field or use a wider implement"
        )
    far = max(math.hypot(x, y) for x, y in plan.waypoints)
    if far > req.max_waypoint_distance_m:
        raise PlanError(
            f"a waypoint lies {far:.0f} m from the mission origin, beyond the robot's "
            f"max_waypoint_distance_m {req.max_waypoint_distance_m:.0f} m; raise "
            "[mission] max_waypoint_distance_m in robot.toml (or --max-distance here)"
        )


__all__ = [
    "HEADLAND",
    "ROW",
    "TRANSIT",
    "TURN",
    "WORKING_KINDS",
    "FieldPlan",
    "PlanError",
    "PlanRequest",
    "auto_angle",
    "count_rows",
    "plan_field",
    "shapely",
]
