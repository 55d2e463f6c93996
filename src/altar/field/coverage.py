"""Coverage accounting: what a trajectory covered, missed, overlapped and trod, against its plan.

Everything is computed from a trajectory (the true one in the simulator, the logged one on a
robot) and the plan's geometry, never from what the controller reports:
- working samples: those whose geometric segment (simulation.md's membership) is a row or a
  headland pass; a working *pass* is a run of consecutive working samples;
- the implement's strip: width W, centred, square to the path, swept over each pass;
- overlap: the area inside ≥ 2 distinct passes, minus the same area of the plan itself (its passes
  swept along the polyline with the same membership rule), in percentage points of the field;
- the body: the vehicle's rectangle (length × width) at every sample near or over the boundary;
- crop trodden: the true wheel strips (each tyre's width, centred at ± half the track) outside the
  same strips swept along the plan's polyline, within the field, counted on a 0.02 m raster.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import cast

import numpy as np
import shapely
from shapely.geometry import LineString, Polygon, box
from shapely.geometry.base import BaseGeometry

from altar.field.plan import WORKING_KINDS, FieldPlan
from altar.planning.route import RouteParams
from altar.planning.segments import change_segment_distance, next_angle
from altar.vehicle.params import VehicleParams

XY = tuple[float, float]

RASTER_M = 0.02
#: Simplification of the sampled paths before sweeping strips (m): far below the raster.
SIMPLIFY_M = 0.002
TILE_M = 4.0
#: Strips are swept in chunks this long (m), shorter than any headland ring.
CHUNK_M = 20.0
#: Scoring radius of simulation.md's segment membership (m).
SCORING_RADIUS_M = 1.02
#: Every overlay here snaps to this grid (m). GEOS's floating overlay (3.13 and 3.14 alike)
#: loses whole pieces of a union of strips that touch along collinear edges: a 150 m row swept
#: in 20 m chunks came out 120 m² (libgeos/geos#1344); snap-rounding is robust against it.
GRID_M = 1e-6


def _areal(g: BaseGeometry) -> BaseGeometry:
    """The polygons of an overlay's result (two strips that touch meet in a line too, and a
    snapped overlay refuses mixed dimensions)."""
    if g.geom_type in ("Polygon", "MultiPolygon"):
        return g
    polys = [
        p
        for p in shapely.get_parts(shapely.get_parts(g))
        if p.geom_type == "Polygon" and not p.is_empty
    ]
    return shapely.MultiPolygon(polys) if polys else Polygon()


# The snapped overlays leave the floating-point flags of GEOS's arithmetic set (a division by
# zero on a degenerate edge, with a correct result), which numpy reports as warnings.
def cover_union(geoms: Sequence[BaseGeometry]) -> BaseGeometry:
    """Union of coverage pieces, snapped to GRID_M (see there)."""
    if not len(geoms):
        return Polygon()
    with np.errstate(all="ignore"):
        return _areal(shapely.union_all([_areal(g) for g in geoms], grid_size=GRID_M))


def _and(a: BaseGeometry, b: BaseGeometry) -> BaseGeometry:
    with np.errstate(all="ignore"):
        return _areal(shapely.intersection(_areal(a), _areal(b), grid_size=GRID_M))


def _minus(a: BaseGeometry, b: BaseGeometry) -> BaseGeometry:
    with np.errstate(all="ignore"):
        return _areal(shapely.difference(_areal(a), _areal(b), grid_size=GRID_M))


@dataclass(frozen=True, slots=True)
class Coverage:
    figures: dict[str, float]
    covered: BaseGeometry
    skipped: BaseGeometry
    overlap: BaseGeometry
    trodden: BaseGeometry
    outside: BaseGeometry


def _runs(flags: Sequence[bool]) -> list[tuple[int, int]]:
    out: list[tuple[int, int]] = []
    i, n = 0, len(flags)
    while i < n:
        if flags[i]:
            j = i
            while j + 1 < n and flags[j + 1]:
                j += 1
            out.append((i, j + 1))
            i = j + 1
        else:
            i += 1
    return out


def _strip(xs: np.ndarray, ys: np.ndarray, half: float) -> BaseGeometry | None:
    """The implement's strip over one pass, swept in chunks of about CHUNK_M: a buffer of a line
    that closes on itself (a headland ring run on past its start) would fill the ring's inside."""
    if len(xs) < 2:
        return None
    step = np.hypot(np.diff(xs), np.diff(ys))
    s = np.concatenate([[0.0], np.cumsum(step)])
    if s[-1] <= 0.0:
        return None
    cuts = np.searchsorted(s, np.arange(0.0, s[-1], CHUNK_M)[1:])
    bounds = [0, *cuts.tolist(), len(xs) - 1]
    parts = []
    for a, b in itertools.pairwise(bounds):
        if b <= a:
            continue
        line = LineString(np.column_stack([xs[a : b + 1], ys[a : b + 1]])).simplify(SIMPLIFY_M)
        if line.length > 0.0:
            parts.append(line.buffer(half, cap_style="flat", quad_segs=4))
    return cover_union(parts) if parts else None


def _multi_covered(strips: list[BaseGeometry]) -> BaseGeometry:
    """Area inside at least two of the strips."""
    if len(strips) < 2:
        return Polygon()
    tree = shapely.STRtree(strips)
    parts = []
    for k, s in enumerate(strips):
        cands = [j for j in tree.query(s) if j < k]
        if cands:
            inter = _and(s, cover_union([strips[j] for j in cands]))
            if not inter.is_empty:
                parts.append(inter)
    return cover_union(parts)


def plan_segments_per_point(
    waypoints: Sequence[XY], step_m: float = 0.05
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The plan's polyline sampled every step_m, with simulation.md's segment membership."""
    rp = RouteParams()
    xs: list[float] = []
    ys: list[float] = []
    seg: list[int] = []
    n = len(waypoints) - 1
    for i in range(n):
        (ax, ay), (bx, by) = waypoints[i], waypoints[i + 1]
        length = math.hypot(bx - ax, by - ay)
        if i + 1 < n:
            change = change_segment_distance(
                next_angle(waypoints[i], waypoints[i + 1], waypoints[i + 2]),
                length,
                SCORING_RADIUS_M,
                rp.min_change_distance_m,
            )
        else:
            change = 0.0
        m = max(1, math.ceil(length / step_m))
        for j in range(m):
            s = length * j / m
            xs.append(ax + (bx - ax) * s / length)
            ys.append(ay + (by - ay) * s / length)
            seg.append(i if length - s > change else i + 1)
    if n >= 0 and waypoints:
        xs.append(waypoints[-1][0])
        ys.append(waypoints[-1][1])
        seg.append(max(n - 1, 0))
    return np.asarray(xs), np.asarray(ys), np.asarray(seg)


def planned_cover(plan: FieldPlan) -> BaseGeometry:
    """What the plan itself covers: its strips swept along its polyline, each sample on the
    segment simulation.md's membership gives it (a vehicle leaves a segment its change distance
    before a corner) — the ceiling a perfectly tracking vehicle reaches."""
    xs, ys, seg = plan_segments_per_point(plan.waypoints)
    strips = _passes(xs, ys, [plan.is_working(int(k)) for k in seg], plan.width_m / 2.0)
    return _and(cover_union(strips), plan.field)


def _passes(
    xs: np.ndarray, ys: np.ndarray, working: Sequence[bool], half: float
) -> list[BaseGeometry]:
    out = []
    for a, b in _runs(working):
        s = _strip(xs[a:b], ys[a:b], half)
        if s is not None:
            out.append(s)
    return out


def _wheel_lines(
    xs: np.ndarray, ys: np.ndarray, hs: np.ndarray, offset: float, half_tyre: float
) -> BaseGeometry:
    parts = []
    for sign in (1.0, -1.0):
        wx = xs - sign * np.sin(hs) * offset
        wy = ys + sign * np.cos(hs) * offset
        s = _strip(wx, wy, half_tyre)
        if s is not None:
            parts.append(s)
    return cover_union(parts)


def raster_area(geom: BaseGeometry, cell_m: float = RASTER_M) -> float:
    """Area of the cells of a cell_m grid (anchored at the origin) whose centres lie in geom."""
    if geom.is_empty:
        return 0.0
    x0, y0, x1, y1 = geom.bounds
    count = 0
    tx = np.arange(math.floor(x0 / TILE_M) * TILE_M, x1, TILE_M)
    ty = np.arange(math.floor(y0 / TILE_M) * TILE_M, y1, TILE_M)
    tiles = [box(a, b, a + TILE_M, b + TILE_M) for a in tx for b in ty]
    pieces = shapely.intersection(geom, np.asarray(tiles, dtype=object))
    cells = round(TILE_M / cell_m)
    offs = (np.arange(cells) + 0.5) * cell_m
    for tile, piece in zip(tiles, pieces, strict=True):
        if piece.is_empty or piece.area <= 0.0:
            continue
        bx, by = tile.bounds[0], tile.bounds[1]
        gx, gy = np.meshgrid(bx + offs, by + offs)
        shapely.prepare(piece)
        count += int(np.count_nonzero(shapely.contains_xy(piece, gx.ravel(), gy.ravel())))
    return count * cell_m * cell_m


def _body_outside(
    field: Polygon,
    xs: np.ndarray,
    ys: np.ndarray,
    hs: np.ndarray,
    vehicle: VehicleParams,
) -> BaseGeometry:
    reach = math.hypot(vehicle.length_m / 2.0, vehicle.width_m / 2.0)
    pts = shapely.points(xs, ys)
    near = (shapely.distance(pts, field.boundary) < reach + 0.01) | ~shapely.contains_xy(
        field, xs, ys
    )
    idx = np.nonzero(near)[0]
    if len(idx) == 0:
        return Polygon()
    hl, hw = vehicle.length_m / 2.0, vehicle.width_m / 2.0
    c, s = np.cos(hs[idx]), np.sin(hs[idx])
    x, y = xs[idx], ys[idx]
    corners = []
    for a, b in ((hl, hw), (-hl, hw), (-hl, -hw), (hl, -hw)):
        corners.append(np.column_stack([x + c * a - s * b, y + s * a + c * b]))
    rings = np.stack(corners, axis=1)
    bodies = cast("np.ndarray", shapely.polygons(rings)).tolist()
    return _minus(cover_union(bodies), field)


@dataclass(frozen=True, slots=True)
class Run:
    """One vehicle's trajectory with its per-sample working flags (from the geometry)."""

    t: Sequence[float]
    x: Sequence[float]
    y: Sequence[float]
    heading: Sequence[float]
    working: Sequence[bool]
    speed: Sequence[float] | None = None
    #: The polyline this vehicle was sent (its wheel strips are not crop trodden); None: the
    #: plan's.
    path: Sequence[XY] | None = None


def coverage(
    plan: FieldPlan,
    t: Sequence[float],
    x: Sequence[float],
    y: Sequence[float],
    heading: Sequence[float],
    segment: Sequence[int],
    vehicle: VehicleParams,
    speed: Sequence[float] | None = None,
) -> Coverage:
    """The coverage figures of a trajectory whose samples carry their geometric segment."""
    working = [plan.is_working(int(k)) for k in segment]
    return team_coverage(plan, [Run(t, x, y, heading, working, speed)], vehicle)


def team_coverage(plan: FieldPlan, runs: Sequence[Run], vehicle: VehicleParams) -> Coverage:
    """The coverage figures of one or several vehicles working one field (altar.fleet): strips,
    overlap and bodies over all of them; each vehicle's wheels against its own sent path."""
    field = plan.field
    half = plan.width_m / 2.0
    strips: list[BaseGeometry] = []
    trodden_parts: list[BaseGeometry] = []
    outside_parts: list[BaseGeometry] = []
    offset = vehicle.track_width_m / 2.0
    half_tyre = vehicle.tire_width_m / 2.0
    plan_line = LineString(plan.waypoints)
    dist = work_s = turn_s = 0.0
    for run in runs:
        xs, ys = np.asarray(run.x, float), np.asarray(run.y, float)
        hs = np.asarray(run.heading, float)
        working = [bool(w) for w in run.working]
        strips += _passes(xs, ys, working, half)
        true_w = _wheel_lines(xs, ys, hs, offset, half_tyre)
        line = LineString(run.path) if run.path is not None and len(run.path) >= 2 else plan_line
        plan_w = _minus(
            line.buffer(offset + half_tyre, cap_style="flat", quad_segs=4),
            line.buffer(max(offset - half_tyre, 1e-6), cap_style="flat", quad_segs=4),
        )
        trodden_parts.append(_minus(true_w, plan_w))
        outside_parts.append(_body_outside(field, xs, ys, hs, vehicle))
        dist += float(np.sum(np.hypot(np.diff(xs), np.diff(ys)))) if len(xs) > 1 else 0.0
        ts = np.asarray(run.t, float)
        dt = np.diff(ts) if len(ts) > 1 else np.zeros(0)
        w_arr = np.asarray(working[:-1], bool) if len(working) > 1 else np.zeros(0, bool)
        moving = np.ones_like(w_arr)
        if run.speed is not None and len(run.speed) > 1:
            moving = np.abs(np.asarray(run.speed, float)[:-1]) > 0.01
        work_s += float(np.sum(dt[w_arr & moving]))
        turn_s += float(np.sum(dt[~w_arr & moving]))
    covered = _and(cover_union(strips), field)
    multi = _and(_multi_covered(strips), field)

    pxs, pys, pseg = plan_segments_per_point(plan.waypoints)
    p_working = [plan.is_working(int(k)) for k in pseg]
    plan_multi = _and(_multi_covered(_passes(pxs, pys, p_working, half)), field)
    trodden = _and(cover_union(trodden_parts), field)
    outside = cover_union(outside_parts)

    field_m2 = float(field.area)
    figures = {
        "field_m2": field_m2,
        "coverage_ratio": float(covered.area) / field_m2 if field_m2 > 0 else 0.0,
        "skipped_m2": max(0.0, field_m2 - float(covered.area)),
        "overlap_pp": 100.0 * (float(multi.area) - float(plan_multi.area)) / field_m2,
        "outside_m2": float(outside.area),
        "crop_trodden_m2": raster_area(trodden),
        "distance_m": dist,
        "work_time_s": work_s,
        "turn_time_s": turn_s,
    }
    return Coverage(
        figures=figures,
        covered=covered,
        skipped=_minus(field, covered),
        overlap=multi,
        trodden=trodden,
        outside=outside,
    )


__all__ = [
    "WORKING_KINDS",
    "Coverage",
    "Run",
    "cover_union",
    "coverage",
    "plan_segments_per_point",
    "planned_cover",
    "raster_area",
    "team_coverage",
]
