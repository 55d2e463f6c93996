"""A field boundary in WGS-84 and its validated form in a local ENU frame (metres).

Readers (formats.py) produce a `FieldBoundary` of lon/lat rings; `to_local` checks it (closed,
not self-intersecting, inside the UTM domain) and returns shapely polygons in the local frame
whose origin is the boundary's first vertex unless another is given.
"""

from __future__ import annotations

from dataclasses import dataclass

import shapely
from shapely.geometry import MultiPolygon, Polygon
from shapely.validation import explain_validity

from altar.geo import MAX_UTM_LAT_DEG, MIN_UTM_LAT_DEG, GeoError, LocalFrame

LonLat = tuple[float, float]
Ring = tuple[LonLat, ...]

#: Rings closer than this (m) between first and last vertex count as closed (file round-off).
CLOSE_TOLERANCE_M = 0.01


class FieldError(ValueError):
    """A field that cannot be planned: the message names the file, the part and the problem."""


@dataclass(frozen=True, slots=True)
class FieldPart:
    """One polygon: its exterior ring and holes (obstacles), (lon, lat) degrees, each closed."""

    exterior: Ring
    holes: tuple[Ring, ...] = ()


@dataclass(frozen=True, slots=True)
class FieldBoundary:
    """Every polygon a field file holds, in WGS-84 (lon, lat) order as the files store them."""

    parts: tuple[FieldPart, ...]
    source: str = "<field>"

    @property
    def first_vertex(self) -> tuple[float, float]:
        """(lat, lon) of the first vertex of the first exterior ring: the default origin."""
        lon, lat = self.parts[0].exterior[0]
        return lat, lon


@dataclass(frozen=True, slots=True)
class LocalField:
    """The field in a local frame: one polygon (holes = obstacles), with the frame it is in."""

    polygon: Polygon
    frame: LocalFrame
    source: str
    part: int

    @property
    def origin(self) -> tuple[float, float]:
        return self.frame.origin_lat_deg, self.frame.origin_lon_deg

    @property
    def area_m2(self) -> float:
        return float(self.polygon.area)


def _check_ring(ring: Ring, what: str, source: str) -> None:
    if len(ring) < 4:
        raise FieldError(f"{source}: {what} has {len(ring)} vertices; a ring needs at least 4")
    for lon, lat in ring:
        if not MIN_UTM_LAT_DEG <= lat <= MAX_UTM_LAT_DEG:
            raise FieldError(
                f"{source}: {what}: latitude {lat!r} is outside the UTM domain [-80, 84] degrees"
            )
        if not -180.0 <= lon <= 180.0:
            raise FieldError(f"{source}: {what}: longitude {lon!r} is outside [-180, 180]")


def _local_ring(ring: Ring, frame: LocalFrame, what: str, source: str) -> list[tuple[float, float]]:
    try:
        pts = [frame.to_local(lat, lon) for lon, lat in ring]
    except GeoError as e:
        raise FieldError(f"{source}: {what}: {e}") from None
    (x0, y0), (x1, y1) = pts[0], pts[-1]
    if (x1 - x0) ** 2 + (y1 - y0) ** 2 > CLOSE_TOLERANCE_M**2:
        raise FieldError(
            f"{source}: {what} is not closed: its last vertex is "
            f"{((x1 - x0) ** 2 + (y1 - y0) ** 2) ** 0.5:.2f} m from its first"
        )
    pts[-1] = pts[0]
    return pts


def part_names(boundary: FieldBoundary) -> str:
    return ", ".join(f"{i + 1}" for i in range(len(boundary.parts)))


def to_local(
    boundary: FieldBoundary, part: int | None = None, origin: tuple[float, float] | None = None
) -> LocalField:
    """The chosen part (1-based; None: the only one) as a valid polygon in a local frame.

    Raises FieldError for an unclosed ring, a ring outside the UTM domain, a self-intersecting
    ring or holes that cross the exterior, and for a file of several parts without `part`.
    """
    src = boundary.source
    if not boundary.parts:
        raise FieldError(f"{src}: no polygon found")
    if part is None:
        if len(boundary.parts) > 1:
            raise FieldError(
                f"{src} holds {len(boundary.parts)} separate polygons; choose one with "
                f"--part N (N in {part_names(boundary)})"
            )
        part = 1
    if not 1 <= part <= len(boundary.parts):
        raise FieldError(f"{src}: part {part} does not exist (parts: {part_names(boundary)})")
    fp = boundary.parts[part - 1]
    label = f"polygon {part}" if len(boundary.parts) > 1 else "boundary"
    _check_ring(fp.exterior, f"{label} exterior", src)
    for i, h in enumerate(fp.holes):
        _check_ring(h, f"{label} hole {i + 1}", src)
    lat0, lon0 = origin if origin is not None else (fp.exterior[0][1], fp.exterior[0][0])
    try:
        frame = LocalFrame.at(lat0, lon0)
    except GeoError as e:
        raise FieldError(f"{src}: origin: {e}") from None
    shell = _local_ring(fp.exterior, frame, f"{label} exterior", src)
    holes = [_local_ring(h, frame, f"{label} hole {i + 1}", src) for i, h in enumerate(fp.holes)]
    for what, ring in [(f"{label} exterior", shell)] + [
        (f"{label} hole {i + 1}", h) for i, h in enumerate(holes)
    ]:
        lr = shapely.LinearRing(ring)
        if not lr.is_simple:
            raise FieldError(
                f"{src}: {what} is self-intersecting ({explain_validity(Polygon(ring))})"
            )
    poly = Polygon(shell, holes)
    if not poly.is_valid:
        raise FieldError(f"{src}: {label}: {explain_validity(poly)}")
    poly = shapely.normalize(poly)
    if isinstance(poly, MultiPolygon) or poly.area <= 0.0:
        raise FieldError(f"{src}: {label} has no area")
    return LocalField(poly, frame, src, part)
