"""Corners moved in from the boundary so the body's sweep stays inside it.

The first headland pass runs where the implement's edge meets the boundary (W/2 from it, or the
body's half width plus the tracking margin, whichever is more), so no sliver along the boundary
goes unworked. But in a corner the body reaches further than on a straight: its outer front
corner swings out past the exit line, its rear past the entry line, its inner side past a reflex
corner's vertex (0.57 m from the lines at 90° for the RobuROC4, `turns.corner_sweeps`). So each
headland corner (and each corner where a transit meets a headland pass) whose neighbourhood lies
nearer the boundary than that reach plus the tracking margin is moved away from the boundary by
the difference: both legs' lines move by it (the corner goes to where the moved lines meet) over
the length the turn takes, then ramp back to where they were over RAMP_M, corners of a few
degrees. A leg too short for its ramp moves whole, its far end sliding along the leg after it.
The unworked ground this leaves is a wedge a decimetre wide at each such corner instead of a
sliver round the whole field. A move that would leave a corner near it undrivable is not made.

Where that refuses the corners of a curved stretch (legs of 1-2 m between corners of 10-40°,
round holes and bumps: no room for ramps), the run of them moves whole, every leg shifted by the
run's largest move, ramping back only at its two ends; and a corner still too near after that
moves alone (`_nudged`). On the Estonian parcel at 1.0 m the body's footprint outside the
boundary, driven, went 0.093 -> 0.061 m² with the runs and to 0.000 with the nudges.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from shapely.geometry import LineString, Point, Polygon
from shapely.geometry.base import BaseGeometry
from shapely.ops import nearest_points

from altar.field.space import HEADLAND, MIN_WAYPOINT_GAP_M, TRANSIT, misfits
from altar.field.turns import TRACKING_MARGIN_M, CornerSweeps, TurnNeeds, corner_room_m
from altar.planning.segments import turn_angle

XY = tuple[float, float]

#: Kinds of legs whose corners may move: a headland pass's, and where a transit meets one.
MOVABLE = (HEADLAND, TRANSIT)
#: Length (m) over which a moved leg returns to its line.
RAMP_M = 2.0
#: Corners turning less than this (rad) are left alone: the body sweeps hardly more than on a
#: straight, and the ramps themselves are such corners.
MIN_TURN_RAD = math.radians(4.0)
#: A deficit below this (m) is not worth a move.
MIN_SHIFT_M = 0.005
#: Moves carry this much more than the deficit (m): the ramps tilt the legs a little.
SHIFT_SLACK_M = 0.01
#: A leg whose nearest boundary point lies this close to its own line (as a fraction of the
#: distance) has the boundary ahead of it, not beside it: it is not moved sideways.
BESIDE_MIN = 0.3


@dataclass(frozen=True, slots=True)
class Move:
    """A route point's displacement (m) and the length (m) of leg either side that moves with it
    before ramping back."""

    dx: float
    dy: float
    hold_m: float
    #: The hold on the leg before / after when it differs (a run of corners moved together
    #: keeps its legs inside the run moved whole).
    before_m: float | None = None
    after_m: float | None = None


NONE = Move(0.0, 0.0, 0.0)


def _movable(before: str, after: str) -> bool:
    return before in MOVABLE and after in MOVABLE and HEADLAND in (before, after)


def _along(a: XY, b: XY, s: float) -> XY:
    d = math.dist(a, b)
    f = s / d if d > 0 else 0.0
    return (a[0] + (b[0] - a[0]) * f, a[1] + (b[1] - a[1]) * f)


def _unit(a: XY, b: XY) -> XY:
    d = math.dist(a, b)
    return ((b[0] - a[0]) / d, (b[1] - a[1]) / d)


def _away_normal(p0: XY, p1: XY, edge: BaseGeometry) -> XY | None:
    """The unit normal of the piece p0–p1 pointing away from the boundary point nearest its
    middle, or None when that point lies ahead of the piece rather than beside it (judged at the
    middle: at the corner itself the nearest point may lie on the other leg's side)."""
    mid = Point((p0[0] + p1[0]) / 2.0, (p0[1] + p1[1]) / 2.0)
    _, on_edge = nearest_points(mid, edge)
    tx, ty = _unit(p0, p1)
    rx, ry = on_edge.x - mid.x, on_edge.y - mid.y
    dist = math.hypot(rx, ry)
    if dist < 1e-9:
        return None
    side = tx * ry - ty * rx  # > 0: the boundary is left of the piece
    if abs(side) < BESIDE_MIN * dist:
        return None
    return (ty, -tx) if side > 0 else (-ty, tx)


def _hold_m(sweeps: CornerSweeps, needs: TurnNeeds, turn: float, hold_extra_m: float) -> float:
    """Leg length that moves with a corner: what the turn takes plus the body's half length, and
    at least the room the corner planner needs (the moved corner's legs end where the ramps
    begin)."""
    room = 2.0 * corner_room_m(needs, abs(turn) + math.radians(10.0))
    return max(sweeps.tangent_at(turn) + hold_extra_m, room)


def corner_moves(
    points: Sequence[XY],
    kinds: Sequence[str],
    field: Polygon,
    sweeps: CornerSweeps,
    needs: TurnNeeds,
    hold_extra_m: float,
) -> list[Move]:
    """Per route point, how it moves (NONE for most); see the module's doc."""
    edge = field.boundary
    moves = [NONE for _ in points]
    n = len(points)
    for i in range(1, n - 1):
        if not _movable(kinds[i - 1], kinds[i]):
            continue
        a, v, c = points[i - 1], points[i], points[i + 1]
        if math.dist(a, v) < 1e-9 or math.dist(v, c) < 1e-9:
            continue
        turn = turn_angle(a, v, c)
        if abs(turn) < MIN_TURN_RAD:
            continue
        hold = _hold_m(sweeps, needs, turn, hold_extra_m)
        p_in = _along(v, a, min(hold, math.dist(a, v)))
        p_out = _along(v, c, min(hold, math.dist(v, c)))
        deficit = (
            sweeps.reach_at(turn) + TRACKING_MARGIN_M - LineString([p_in, v, p_out]).distance(edge)
        )
        if deficit < MIN_SHIFT_M:
            continue
        shift = deficit + SHIFT_SLACK_M
        n1, n2 = _away_normal(p_in, v, edge), _away_normal(v, p_out, edge)
        if n1 is not None and n2 is not None:
            k = 1.0 + n1[0] * n2[0] + n1[1] * n2[1]
            if k < 0.3:  # nearly a reversal: the lines' meeting point runs off
                continue
            d = ((n1[0] + n2[0]) * shift / k, (n1[1] + n2[1]) * shift / k)
        elif n1 is not None or n2 is not None:
            nn = n1 if n1 is not None else n2
            assert nn is not None
            d = (nn[0] * shift, nn[1] * shift)
        else:
            continue
        moves[i] = Move(d[0], d[1], hold)
    return moves


def _short_legs(points: Sequence[XY], kinds: Sequence[str], moves: list[Move]) -> list[Move]:
    """A moved corner's leg too short to hold and ramp moves whole: its far end slides along its
    other leg until this leg's line has moved as far as the corner's. The far end's own move is
    replaced when it is where a transit meets the pass (the transit's line may slide; a ring's
    seam ends a leg after its first corner again)."""
    out = list(moves)
    for i, m in enumerate(moves):
        if m.hold_m == 0.0:
            continue
        for j, k in ((i - 1, i - 2), (i + 1, i + 2)):
            if not (0 <= k < len(points)) or (out[j].hold_m == 0.0 and out[j] is not NONE):
                continue
            junction = TRANSIT in (kinds[min(j, k)], kinds[min(i, j)])
            if moves[j] is not NONE and not junction:
                continue
            if math.dist(points[i], points[j]) >= m.hold_m + RAMP_M:
                continue
            tx, ty = _unit(points[i], points[j])
            nx, ny = -ty, tx  # the short leg's normal; its move across the leg is m·n
            across = m.dx * nx + m.dy * ny
            ox, oy = _unit(points[j], points[k])
            dot = ox * nx + oy * ny
            if abs(dot) < 0.3:
                continue
            s = across / dot
            out[j] = Move(ox * s, oy * s, 0.0)
    return out


def _weight(s: float, hold: float) -> float:
    if s <= hold:
        return 1.0
    return max(0.0, 1.0 - (s - hold) / RAMP_M)


def _leg(a: XY, b: XY, ma: Move, mb: Move) -> list[XY]:
    """Interior points of leg a→b: each moved end's move holds over its hold length, then ramps
    to nothing over RAMP_M; where the two meet on a short leg the larger wins."""
    length = math.dist(a, b)
    ha = ma.after_m if ma.after_m is not None else ma.hold_m
    hb = mb.before_m if mb.before_m is not None else mb.hold_m
    marks: set[float] = set()
    if ma is not NONE and ha > 0.0:
        marks |= {ha, ha + RAMP_M}
    if mb is not NONE and hb > 0.0:
        marks |= {length - hb, length - hb - RAMP_M}
    out = []
    for s in sorted(x for x in marks if 0.0 < x < length):
        wa = _weight(s, ha) if ha > 0.0 else 0.0
        wb = _weight(length - s, hb) if hb > 0.0 else 0.0
        ea = wa * math.hypot(ma.dx, ma.dy)
        eb = wb * math.hypot(mb.dx, mb.dy)
        p = _along(a, b, s)
        if ea >= eb:
            out.append((p[0] + wa * ma.dx, p[1] + wa * ma.dy))
        else:
            out.append((p[0] + wb * mb.dx, p[1] + wb * mb.dy))
    return out


def _moved(p: XY, m: Move) -> XY:
    return (p[0] + m.dx, p[1] + m.dy)


def _polyline(points: Sequence[XY], moves: Sequence[Move]) -> tuple[list[XY], list[int]]:
    """The points moved, with each leg's ramp points; and per output point the leg it lies on."""
    out = [_moved(points[0], moves[0])]
    legs: list[int] = []
    for j in range(len(points) - 1):
        end = _moved(points[j + 1], moves[j + 1])
        for q in _leg(points[j], points[j + 1], moves[j], moves[j + 1]):
            # No waypoint nearer its neighbours than the route allows.
            if min(math.dist(q, out[-1]), math.dist(q, end)) >= MIN_WAYPOINT_GAP_M:
                out.append(q)
                legs.append(j)
        if math.dist(end, out[-1]) > 1e-3:
            out.append(end)
            legs.append(j)
    return out, legs


def keep_corners_in(
    points: Sequence[XY],
    kinds: Sequence[str],
    field: Polygon,
    sweeps: CornerSweeps,
    needs: TurnNeeds,
    hold_extra_m: float,
) -> tuple[list[XY], list[str]]:
    """The route with every headland corner too near the boundary moved in (see the module's
    doc); kinds per segment, each inserted point's leg keeping its kind."""
    proposed = _short_legs(
        points, kinds, corner_moves(points, kinds, field, sweeps, needs, hold_extra_m)
    )
    moves = [NONE for _ in points]
    for i, m in enumerate(proposed):
        if m is NONE or m.hold_m == 0.0:
            continue
        lo, hi = max(0, i - 3), min(len(points), i + 4)
        local = [NONE] * (hi - lo)
        for j in range(lo, hi):
            if j == i or (abs(j - i) == 1 and proposed[j].hold_m == 0.0):
                local[j - lo] = proposed[j]
        moved, _ = _polyline(points[lo:hi], local)
        if misfits(needs, moved) <= misfits(needs, list(points[lo:hi])) and _inside(field, moved):
            for j in range(lo, hi):
                if local[j - lo] is not NONE:
                    moves[j] = local[j - lo]
    for first, last in _refused_runs(proposed, moves):
        run = _offset_run(points, kinds, first, last, proposed, field)
        if run is not None:
            lo, hi = max(0, run[0][0] - 3), min(len(points), run[-1][0] + 4)
            local = [NONE] * (hi - lo)
            for j, m in run:
                local[j - lo] = m
            moved, _ = _polyline(points[lo:hi], local)
            before = misfits(needs, list(points[lo:hi]))
            if misfits(needs, moved) <= before and _inside(field, moved):
                for j, m in run:
                    moves[j] = m
    if all(m is NONE for m in moves):
        pts, out_kinds = list(points), list(kinds)
    else:
        moved_pts, legs = _polyline(points, moves)
        pts, out_kinds = _drop_collinear(moved_pts, [kinds[j] for j in legs])
    return _nudged(pts, out_kinds, field, sweeps, needs, hold_extra_m)


#: A nudged vertex moves at most this far (m), and by at most this multiple of its deficit.
NUDGE_MAX_M = 0.3
NUDGE_GAIN_MAX = 2.5


def _nudged(
    points: list[XY],
    kinds: list[str],
    field: Polygon,
    sweeps: CornerSweeps,
    needs: TurnNeeds,
    hold_extra_m: float,
) -> tuple[list[XY], list[str]]:
    """Corners still too near the boundary (their moves were refused: a curved stretch of short
    legs has no room for ramps) move alone: the vertex goes away from the boundary by enough
    that its legs have moved by the deficit where the turn is driven (a tangent length from it),
    if no corner near it becomes undrivable. A leg longer than twice the hold and a ramp keeps
    its line beyond them (a point is added there): tilted whole, a 39 m leg left 2.6 m²
    unworked."""
    pts, out_kinds = list(points), list(kinds)
    wanted = corner_moves(pts, out_kinds, field, sweeps, needs, hold_extra_m)
    # From the end, so a point added after a corner leaves the ones before it where they were.
    for i in range(len(wanted) - 2, 0, -1):
        m = wanted[i]
        if m is NONE or m.hold_m == 0.0:
            continue
        keep = m.hold_m + RAMP_M
        # (Only where the rest of the leg is no shorter: a stub would be an undrivable corner.)
        far = 2.0 * keep
        before = _along(pts[i], pts[i - 1], keep) if math.dist(pts[i - 1], pts[i]) > far else None
        after = _along(pts[i], pts[i + 1], keep) if math.dist(pts[i], pts[i + 1]) > far else None
        a = before if before is not None else pts[i - 1]
        c = after if after is not None else pts[i + 1]
        turn = turn_angle(a, pts[i], c)
        leg = min(math.dist(a, pts[i]), math.dist(pts[i], c))
        gain = min(NUDGE_GAIN_MAX, 1.0 / max(1e-3, 1.0 - sweeps.tangent_at(turn) / leg))
        size = math.hypot(m.dx, m.dy)
        scale = min(gain, NUDGE_MAX_M / size) if size > 0.0 else 0.0
        cand = (pts[i][0] + m.dx * scale, pts[i][1] + m.dy * scale)
        lo, hi = max(0, i - 2), min(len(pts), i + 3)
        window = pts[lo:hi]
        moved = [*pts[lo:i], *([before] if before else []), cand]
        moved += [*([after] if after else []), *pts[i + 1 : hi]]
        if misfits(needs, moved) <= misfits(needs, window) and field.contains(Point(cand)):
            pts[i] = cand
            if after is not None:
                pts.insert(i + 1, after)
                out_kinds.insert(i, out_kinds[i])
            if before is not None:
                pts.insert(i, before)
                out_kinds.insert(i - 1, out_kinds[i - 1])
    return pts, out_kinds


#: Refused corners this few points apart form one run.
RUN_GAP = 2
#: A run never grows past this many corners (a whole ring would be the pass moved in).
MAX_RUN = 40


def _refused_runs(proposed: Sequence[Move], moves: Sequence[Move]) -> list[tuple[int, int]]:
    """Runs of corners whose own moves were refused (their ramps would leave a leg too short for
    a corner: curved stretches of 1-2 m legs)."""
    idx = [i for i, m in enumerate(proposed) if m.hold_m > 0.0 and moves[i] is NONE]
    out: list[tuple[int, int]] = []
    for i in idx:
        if out and i - out[-1][1] <= RUN_GAP + 1:
            out[-1] = (out[-1][0], i)
        else:
            out.append((i, i))
    return out


def _offset_run(
    points: Sequence[XY],
    kinds: Sequence[str],
    first: int,
    last: int,
    proposed: Sequence[Move],
    field: Polygon,
) -> list[tuple[int, Move]] | None:
    """A refused run moved whole: grown along the pass to legs long enough to ramp on, every
    leg in it shifted by the run's largest move towards the field (its corners keep their
    angles and legs), ramping back only on the two legs at its ends."""
    hold = max(proposed[i].hold_m for i in range(first, last + 1))
    need = hold + RAMP_M + MIN_WAYPOINT_GAP_M
    a, b = first, last
    n = len(points)
    while a > 1 and kinds[a - 1] == HEADLAND and math.dist(points[a - 1], points[a]) < need:
        a -= 1
    while b < n - 2 and kinds[b] == HEADLAND and math.dist(points[b], points[b + 1]) < need:
        b += 1
    if a < 1 or b > n - 2 or b - a > MAX_RUN:
        return None
    if math.dist(points[a - 1], points[a]) < need or math.dist(points[b], points[b + 1]) < need:
        return None
    delta = max(
        math.hypot(proposed[i].dx, proposed[i].dy)
        for i in range(first, last + 1)
        if proposed[i].hold_m > 0.0
    )
    # Which side of the travel the field lies (one ring: the same side all along the run).
    tx, ty = _unit(points[a], points[a + 1])
    mid = ((points[a][0] + points[a + 1][0]) / 2.0, (points[a][1] + points[a + 1][1]) / 2.0)
    edge = field.boundary
    left = Point(mid[0] - 0.05 * ty, mid[1] + 0.05 * tx).distance(edge)
    right = Point(mid[0] + 0.05 * ty, mid[1] - 0.05 * tx).distance(edge)
    sign = 1.0 if left > right else -1.0
    out = []
    for j in range(a, b + 1):
        u1 = _unit(points[j - 1], points[j])
        u2 = _unit(points[j], points[j + 1])
        n1 = (-u1[1] * sign, u1[0] * sign)
        n2 = (-u2[1] * sign, u2[0] * sign)
        k = 1.0 + n1[0] * n2[0] + n1[1] * n2[1]
        if k < 0.3:
            return None
        move = Move(
            delta * (n1[0] + n2[0]) / k,
            delta * (n1[1] + n2[1]) / k,
            hold,
            before_m=hold if j == a else 1e9,
            after_m=hold if j == b else 1e9,
        )
        out.append((j, move))
    return out


def _inside(field: Polygon, pts: list[XY]) -> bool:
    return all(field.contains(Point(p)) for p in pts)


def _drop_collinear(pts: list[XY], kinds: list[str]) -> tuple[list[XY], list[str]]:
    """Points where the path goes straight on, between legs of one kind, are dropped."""
    out_p, out_k = [pts[0]], []
    for i in range(1, len(pts) - 1):
        if kinds[i - 1] == kinds[i] and abs(turn_angle(out_p[-1], pts[i], pts[i + 1])) < 1e-4:
            continue
        out_p.append(pts[i])
        out_k.append(kinds[i - 1])
    if len(pts) > 1:
        out_p.append(pts[-1])
        out_k.append(kinds[-1])
    return out_p, out_k


__all__ = ["RAMP_M", "Move", "corner_moves", "keep_corners_in"]
