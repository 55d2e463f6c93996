"""Field boundary formats, parsed from text (pure): GeoJSON, KML, WKT (lon lat) and ISOXML.

Every reader returns a FieldBoundary of (lon, lat) rings; checks of the geometry itself (closed,
simple, in the UTM domain) are boundary.to_local's, so they read the same for every format.
ISO 11783-10 TASKDATA.XML: the partfield's PLN with A="1" is the boundary and A="6" an obstacle;
within a PLN, LSG A="1" is the exterior ring and A="2" an interior ring; PNT C is the latitude,
D the longitude.
"""

from __future__ import annotations

import json
import math
import re
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Sequence
from typing import Any

from altar.field.boundary import FieldBoundary, FieldError, FieldPart, LonLat, Ring

FORMATS = ("geojson", "kml", "wkt", "isoxml")


def _num(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise FieldError(f"{where}: coordinate {value!r} is not a number")
    x = float(value)
    if not math.isfinite(x):
        raise FieldError(f"{where}: coordinate {value!r} is not finite")
    return x


def _ring(coords: Any, where: str) -> Ring:
    if not isinstance(coords, list):
        raise FieldError(f"{where}: a ring must be a list of positions, got {coords!r:.60}")
    out: list[LonLat] = []
    for i, p in enumerate(coords):
        if not isinstance(p, list) or len(p) < 2:
            raise FieldError(f"{where}[{i}]: a position must be [lon, lat(, alt)], got {p!r:.60}")
        out.append((_num(p[0], f"{where}[{i}]"), _num(p[1], f"{where}[{i}]")))
    _require_closed(out, where)
    return tuple(out)


def _require_closed(ring: Sequence[LonLat], where: str) -> None:
    # The formats all write the first vertex again at the end; a ring that does not is a broken
    # or truncated file, not one to be closed silently.
    if len(ring) >= 2 and ring[0] != ring[-1]:
        a, b = ring[0], ring[-1]
        if math.hypot(a[0] - b[0], a[1] - b[1]) > 1e-7:
            raise FieldError(
                f"{where}: the ring is not closed (first vertex {a[1]:.7f}, {a[0]:.7f}; "
                f"last {b[1]:.7f}, {b[0]:.7f})"
            )


def _geojson_polygons(geom: Any, where: str) -> list[FieldPart]:
    if not isinstance(geom, dict):
        raise FieldError(f"{where}: geometry must be an object, got {geom!r:.60}")
    kind = geom.get("type")
    coords = geom.get("coordinates")
    if kind == "Polygon":
        polys = [coords]
    elif kind == "MultiPolygon":
        if not isinstance(coords, list):
            raise FieldError(f"{where}: MultiPolygon coordinates must be a list")
        polys = coords
    elif kind == "GeometryCollection":
        out: list[FieldPart] = []
        for i, g in enumerate(geom.get("geometries") or []):
            out += _geojson_polygons(g, f"{where}.geometries[{i}]")
        return out
    else:
        raise FieldError(f"{where}: geometry type {kind!r} is not a Polygon or MultiPolygon")
    parts = []
    for k, poly in enumerate(polys):
        w = f"{where}.polygon[{k}]" if kind == "MultiPolygon" else where
        if not isinstance(poly, list) or not poly:
            raise FieldError(f"{w}: a polygon needs at least its exterior ring")
        rings = [_ring(r, f"{w}.ring[{j}]") for j, r in enumerate(poly)]
        parts.append(FieldPart(rings[0], tuple(rings[1:])))
    return parts


def parse_geojson(text: str, source: str = "<geojson>") -> FieldBoundary:
    """A GeoJSON Geometry, Feature or FeatureCollection of Polygons / MultiPolygons."""
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as e:
        raise FieldError(f"{source}: not valid JSON: {e}") from None
    if not isinstance(doc, dict):
        raise FieldError(f"{source}: a GeoJSON document must be an object")
    parts: list[FieldPart] = []
    if doc.get("type") == "FeatureCollection":
        for i, f in enumerate(doc.get("features") or []):
            g = f.get("geometry") if isinstance(f, dict) else None
            if g is not None:
                parts += _geojson_polygons(g, f"{source}: features[{i}]")
    elif doc.get("type") == "Feature":
        parts = _geojson_polygons(doc.get("geometry"), f"{source}: geometry")
    else:
        parts = _geojson_polygons(doc, source)
    if not parts:
        raise FieldError(f"{source}: no Polygon or MultiPolygon found")
    return FieldBoundary(tuple(parts), source)


def _local(tag: str) -> str:
    return tag.rsplit("}", 1)[-1]


def _children(el: ET.Element, name: str) -> Iterable[ET.Element]:
    return (c for c in el.iter() if _local(c.tag) == name)


def _kml_coords(el: ET.Element, where: str) -> Ring:
    text = next((c.text or "" for c in _children(el, "coordinates")), None)
    if text is None:
        raise FieldError(f"{where}: LinearRing without coordinates")
    out: list[LonLat] = []
    for i, tup in enumerate(text.split()):
        cells = tup.split(",")
        try:
            out.append((float(cells[0]), float(cells[1])))
        except (ValueError, IndexError):
            raise FieldError(f"{where}: coordinate {i} {tup!r} is not lon,lat[,alt]") from None
    _require_closed(out, where)
    return tuple(out)


def _xml(text: str, source: str) -> ET.Element:
    try:
        return ET.fromstring(text)
    except ET.ParseError as e:
        raise FieldError(f"{source}: not valid XML: {e}") from None


def parse_kml(text: str, source: str = "<kml>") -> FieldBoundary:
    """Every KML Polygon (outerBoundaryIs / innerBoundaryIs LinearRings)."""
    root = _xml(text, source)
    parts = []
    for k, poly in enumerate(_children(root, "Polygon")):
        where = f"{source}: Polygon {k + 1}"
        outer = [_kml_coords(b, f"{where} outer") for b in _children(poly, "outerBoundaryIs")]
        if len(outer) != 1:
            raise FieldError(f"{where}: needs exactly one outerBoundaryIs, found {len(outer)}")
        inner = tuple(
            _kml_coords(b, f"{where} inner {j + 1}")
            for j, b in enumerate(_children(poly, "innerBoundaryIs"))
        )
        parts.append(FieldPart(outer[0], inner))
    if not parts:
        raise FieldError(f"{source}: no KML Polygon found")
    return FieldBoundary(tuple(parts), source)


_WKT_KIND = re.compile(r"^\s*(MULTIPOLYGON|POLYGON)\s*(Z|M|ZM)?\s*\(", re.IGNORECASE)


def parse_wkt(text: str, source: str = "<wkt>") -> FieldBoundary:
    """A WKT POLYGON or MULTIPOLYGON in lon lat axis order (as GIS tools write WGS-84)."""
    m = _WKT_KIND.match(text)
    if m is None:
        head = text.strip()[:40]
        raise FieldError(f"{source}: WKT must be a POLYGON or MULTIPOLYGON, got {head!r}")
    body = text[m.end() - 1 :].strip()
    tokens = re.findall(r"\(|\)|,|[^\s(),]+", body)
    pos = 0

    def parse_list(depth: int) -> Any:
        nonlocal pos
        if tokens[pos] != "(":
            raise FieldError(f"{source}: WKT: expected '(' at token {pos}")
        pos += 1
        items: list[Any] = []
        while True:
            if depth == 0:
                coords: list[float] = []
                while pos < len(tokens) and tokens[pos] not in (",", ")"):
                    try:
                        coords.append(float(tokens[pos]))
                    except ValueError:
                        raise FieldError(
                            f"{source}: WKT: {tokens[pos]!r} is not a number"
                        ) from None
                    pos += 1
                if len(coords) < 2:
                    raise FieldError(f"{source}: WKT: a position needs lon lat")
                items.append(coords)
            else:
                items.append(parse_list(depth - 1))
            if pos >= len(tokens):
                raise FieldError(f"{source}: WKT: unexpected end of text")
            if tokens[pos] == ",":
                pos += 1
                continue
            if tokens[pos] == ")":
                pos += 1
                return items
            raise FieldError(f"{source}: WKT: unexpected {tokens[pos]!r}")

    try:
        multi = m.group(1).upper() == "MULTIPOLYGON"
        tree = parse_list(2 if multi else 1)
    except IndexError:
        raise FieldError(f"{source}: WKT: unexpected end of text") from None
    if pos != len(tokens):
        raise FieldError(f"{source}: WKT: text after the geometry: {tokens[pos]!r}")
    polys = tree if multi else [tree]
    parts = []
    for k, poly in enumerate(polys):
        rings = [_ring(r, f"{source}: polygon {k + 1} ring {j + 1}") for j, r in enumerate(poly)]
        parts.append(FieldPart(rings[0], tuple(rings[1:])))
    return FieldBoundary(tuple(parts), source)


def _lsg_ring(lsg: ET.Element, where: str) -> Ring:
    out: list[LonLat] = []
    for i, pnt in enumerate(c for c in lsg if _local(c.tag) == "PNT"):
        try:
            out.append((float(pnt.attrib["D"]), float(pnt.attrib["C"])))
        except (KeyError, ValueError):
            raise FieldError(f"{where}: PNT {i + 1} needs numeric C (lat) and D (lon)") from None
    _require_closed(out, where)
    return tuple(out)


def parse_isoxml(text: str, source: str = "<TASKDATA.XML>") -> FieldBoundary:
    """ISO 11783-10 task data: every partfield's boundary PLN (A="1") minus its obstacles (A="6").

    One part per boundary LSG A="1"; its LSG A="2" rings and every obstacle PLN's exterior rings of
    the same partfield (PFD) become holes.
    """
    root = _xml(text, source)
    parts: list[FieldPart] = []
    pfds = [e for e in root.iter() if _local(e.tag) == "PFD"] or [root]
    for pfd in pfds:
        name = pfd.attrib.get("C") or pfd.attrib.get("A") or "partfield"
        plns = [c for c in pfd if _local(c.tag) == "PLN"]
        outers: list[Ring] = []
        holes: list[Ring] = []
        for j, pln in enumerate(plns):
            kind = pln.attrib.get("A")
            lsgs = [c for c in pln if _local(c.tag) == "LSG"]
            for k, lsg in enumerate(lsgs):
                where = f"{source}: {name} PLN {j + 1} LSG {k + 1}"
                lsg_kind = lsg.attrib.get("A")
                if kind == "1" and lsg_kind == "1":
                    outers.append(_lsg_ring(lsg, where))
                elif (kind == "1" and lsg_kind == "2") or (kind == "6" and lsg_kind == "1"):
                    holes.append(_lsg_ring(lsg, where))
        if len(outers) == 1:
            parts.append(FieldPart(outers[0], tuple(holes)))
        else:
            # Several exteriors: each hole goes with the exterior that contains its first vertex.
            for ring in outers:
                mine = tuple(h for h in holes if _inside(ring, h[0]))
                parts.append(FieldPart(ring, mine))
    if not parts:
        raise FieldError(f'{source}: no PLN A="1" with an LSG A="1" (boundary) found')
    return FieldBoundary(tuple(parts), source)


def _inside(ring: Ring, p: LonLat) -> bool:
    inside = False
    n = len(ring)
    for i in range(n):
        (x1, y1), (x2, y2) = ring[i], ring[(i + 1) % n]
        if (y1 > p[1]) != (y2 > p[1]) and p[0] < x1 + (p[1] - y1) * (x2 - x1) / (y2 - y1):
            inside = not inside
    return inside


def sniff(text: str, name: str = "") -> str:
    """The format of a field file from its name, else from its first characters."""
    low = name.lower()
    if low.endswith((".geojson", ".json")):
        return "geojson"
    if low.endswith(".kml"):
        return "kml"
    if low.endswith(".wkt"):
        return "wkt"
    head = text.lstrip()[:400]
    if head.startswith("{"):
        return "geojson"
    if _WKT_KIND.match(head):
        return "wkt"
    if head.startswith("<"):
        return "isoxml" if "ISO11783_TaskData" in head or "<PFD" in text else "kml"
    raise FieldError(
        f"{name or '<field>'}: not a known field format (GeoJSON, KML, WKT or ISOXML TASKDATA.XML)"
    )


def parse_field(text: str, source: str = "<field>", fmt: str | None = None) -> FieldBoundary:
    kind = fmt or sniff(text, source)
    if kind == "geojson":
        return parse_geojson(text, source)
    if kind == "kml":
        return parse_kml(text, source)
    if kind == "wkt":
        return parse_wkt(text, source)
    if kind == "isoxml":
        return parse_isoxml(text, source)
    raise FieldError(f"{source}: unknown format {kind!r} (known: {', '.join(FORMATS)})")
