"""Rows of a field: parallel lines W apart clipped to the worked area, the row angle with the fewest
rows (`--angle auto`), and cells (a boustrophedon decomposition) for concave fields and holes."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from shapely import affinity
from shapely.geometry import LineString, MultiLineString, Point, Polygon, box

#: Candidate row angles for --angle auto: every degree, plus the long edges' directions.
AUTO_STEP_DEG = 1.0
#: Pieces of a row shorter than this are not worth a turn (m).
MIN_ROW_M = 1.0


def math_dir(angle_deg: float) -> float:
    """Compass bearing of the rows → direction in radians CCW from east."""
    return math.radians(90.0 - angle_deg)


def row_offsets(ymin: float, ymax: float, width: float) -> np.ndarray:
    """Centre lines W apart covering [ymin, ymax], centred so the overhang is equal both sides."""
    h = ymax - ymin
    # A millimetre of slack: a field a hair wider than n rows gets n rows, not n + 1 lying on
    # its edges.
    n = max(1, math.ceil((h - 1e-3) / width))
    first = ymin + (h - n * width) / 2.0 + width / 2.0
    return first + width * np.arange(n)


def rings_xy(poly: Polygon) -> list[np.ndarray]:
    return [np.asarray(poly.exterior.coords)] + [np.asarray(r.coords) for r in poly.interiors]


def count_rows(inner: Polygon, angle_deg: float, width: float) -> int:
    """Number of row pieces at this angle: half the boundary crossings of every row line."""
    phi = math_dir(angle_deg)
    c, s = math.cos(phi), math.sin(phi)
    rings = rings_xy(inner)
    ys_all = [-s * r[:, 0] + c * r[:, 1] for r in rings]
    lo = min(float(y.min()) for y in ys_all)
    hi = max(float(y.max()) for y in ys_all)
    lines = row_offsets(lo, hi, width)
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
    for ring in rings_xy(inner):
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
class Row:
    index: int  # line index across the field
    y: float  # rotated frame
    #: Where the row's centre line crosses the worked area's edge.
    x0: float
    x1: float
    #: Where the row's whole strip (W wide) has left the worked area: beyond x0/x1 where the
    #: edge is oblique, so the strip's outer corner reaches the edge too (set by rows_rotated).
    ex0: float = math.nan
    ex1: float = math.nan


def rows_rotated(inner: Polygon, phi: float, width: float) -> tuple[list[list[Row]], Polygon]:
    rot = affinity.rotate(inner, -phi, origin=(0.0, 0.0), use_radians=True)
    xmin, ymin, xmax, ymax = rot.bounds
    ys = row_offsets(ymin, ymax, width)
    lines = MultiLineString([[(xmin - 1.0, y), (xmax + 1.0, y)] for y in ys])
    cut = rot.intersection(lines)
    by_line: list[list[Row]] = [[] for _ in ys]
    for g in getattr(cut, "geoms", [cut]):
        if not isinstance(g, LineString) or g.is_empty or g.length < MIN_ROW_M:
            continue
        (ax, ay), (bx, _) = g.coords[0], g.coords[-1]
        k = round((ay - ys[0]) / width)
        k = min(max(k, 0), len(ys) - 1)
        by_line[k].append(Row(k, float(ys[k]), min(ax, bx), max(ax, bx)))
    for k, r in enumerate(by_line):
        r.sort(key=lambda row: row.x0)
        _strip_extents(rot, r, k, float(ys[k]), width)
    return by_line, rot


def _strip_extents(rot: Polygon, rows: list[Row], index: int, y: float, width: float) -> None:
    """Set each row's ex0/ex1: the x range of the part of its W-wide strip inside the worked area
    that holds the row (so on an oblique edge the whole strip, not only its centre, is worked)."""
    for r in rows:
        r.ex0, r.ex1 = r.x0, r.x1
    half = width / 2.0 * 0.999
    xmin, _, xmax, _ = rot.bounds
    band = rot.intersection(box(xmin - 1.0, y - half, xmax + 1.0, y + half))
    parts = [g for g in getattr(band, "geoms", [band]) if isinstance(g, Polygon) and not g.is_empty]
    reached = set()
    for r in rows:
        mid = Point((r.x0 + r.x1) / 2.0, y)
        for j, g in enumerate(parts):
            if g.distance(mid) < 1e-6:
                gx0, _, gx1, _ = g.bounds
                # As far as the strip works the area: along an edge at a few degrees to the
                # rows that is far (an old cap of 4 W left a wedge up to W wide along it).
                r.ex0 = min(r.x0, gx0)
                r.ex1 = max(r.x1, gx1)
                reached.add(j)
                break
    rows += _edge_rows(parts, reached, index, y, width)
    rows.sort(key=lambda row: row.ex0)
    _merge_meeting(rows)


def _edge_rows(
    parts: list[Polygon], reached: set[int], index: int, y: float, width: float
) -> list[Row]:
    """Rows for the parts of a line's strip that no row of the line reaches: where an edge of the
    worked area runs nearly along the rows, a line may miss the area by less than W/2 (its centre
    in the innermost headland pass, its strip over unworked ground between that pass and the next
    row: up to W wide along the whole edge). Such a part is worked by the line, between the x
    where its strip first and last touches the area, when it holds at least a MIN_ROW_M row's
    worth of strip."""
    out = []
    for j, g in enumerate(parts):
        gx0, _, gx1, _ = g.bounds
        if j not in reached and gx1 - gx0 >= MIN_ROW_M and g.area >= width * MIN_ROW_M:
            out.append(Row(index, y, gx0, gx1, gx0, gx1))
    return out


def _merge_meeting(rows: list[Row]) -> None:
    """Pieces of one line whose strips' reaches meet are one row: the line leaves the worked area
    only at a pinch narrower than the strip, and two pieces run on past it would work the same
    ground twice (the second half of the first piece then lies under the transit back)."""
    k = 0
    while k + 1 < len(rows):
        a, b = rows[k], rows[k + 1]
        if a.ex1 >= b.ex0:
            rows[k] = Row(a.index, a.y, a.x0, b.x1, a.ex0, max(a.ex1, b.ex1))
            del rows[k + 1]
        else:
            k += 1


def cells(by_line: list[list[Row]]) -> list[list[Row]]:
    """Boustrophedon-style decomposition: a cell continues while every piece overlaps the one
    before it one-to-one."""
    cells: list[list[Row]] = []
    open_: list[list[Row]] = []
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
