"""A geofence from a field: the boundary grown by a margin, its holes as keep-out areas.

The robot judges the fence on the estimated centre of the vehicle (control/chain.py), so the
margin says how far past the field's edge — or into a hole — the centre may go before the safety
stop. The planner keeps the body inside the boundary; the margin only has to absorb what the
plan does not: tracking error, a join from outside, manual driving near the edge.
"""

from __future__ import annotations

import math

import shapely
from shapely.geometry import MultiPolygon, Polygon

from altar.field.boundary import FieldError

Point = tuple[float, float]

#: Default margin (m): the centre may be this far outside the field (or inside a hole).
#: With the body at the boundary on the first pass, a centre 0.5 m out means the vehicle has
#: left its plan by its half-width plus 0.5 m — beyond what the 1 m cross-track abort lets
#: through on a row, so the fence catches the rest (joins, turns, manual driving).
DEFAULT_GEOFENCE_MARGIN_M = 0.5

#: Buffered arcs are simplified to this (m): a fraction of the GPS's own error.
_SIMPLIFY_M = 0.005


def _ring(poly: Polygon) -> tuple[Point, ...]:
    coords = list(poly.exterior.coords)[:-1]  # the chain's rings are implicitly closed
    return tuple((float(x), float(y)) for x, y in coords)


def _parts(geom: object) -> list[Polygon]:
    if isinstance(geom, Polygon):
        return [] if geom.is_empty else [geom]
    if isinstance(geom, MultiPolygon):
        return [g for g in geom.geoms if not g.is_empty]
    return []


def fence_rings(
    field: Polygon, margin_m: float = DEFAULT_GEOFENCE_MARGIN_M
) -> tuple[tuple[Point, ...], tuple[tuple[Point, ...], ...]]:
    """(exterior ring, keep-out rings) of the fence around `field` (local metres).

    The exterior is the boundary grown by `margin_m` (negative: shrunk — the centre must stay
    that far inside); each hole shrinks by the same margin. A hole narrower than twice the
    margin is kept whole: an obstacle never vanishes from the fence.
    """
    if not math.isfinite(margin_m):
        raise FieldError(f"geofence margin {margin_m!r} m is not a finite number")
    shell = _parts(Polygon(field.exterior).buffer(margin_m, quad_segs=4))
    if len(shell) != 1:
        raise FieldError(
            f"a geofence margin of {margin_m:g} m "
            + ("leaves no area" if not shell else "splits the field in parts")
        )
    exterior = _ring(shapely.simplify(shell[0], _SIMPLIFY_M))
    holes: list[tuple[Point, ...]] = []
    for interior in field.interiors:
        hole = Polygon(interior)
        kept = _parts(hole.buffer(-margin_m, quad_segs=4)) or [hole]
        holes.extend(_ring(shapely.simplify(h, _SIMPLIFY_M)) for h in kept)
    return exterior, tuple(holes)
