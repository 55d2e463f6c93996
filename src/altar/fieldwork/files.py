"""Reading field files and writing planned routes (CSV for `altar mcc route send`, GeoJSON)."""

from __future__ import annotations

import json
from pathlib import Path

from altar.field.boundary import FieldBoundary, FieldError, LocalField, to_local
from altar.field.formats import parse_field
from altar.field.plan import FieldPlan
from altar.geo import LocalFrame


def read_field(path: str | Path) -> FieldBoundary:
    """Parse a field file (format from its name or content); FieldError names the problem."""
    p = Path(path)
    try:
        data = p.read_bytes()
    except OSError as e:
        raise FieldError(f"cannot read field file {p}: {e.strerror or e}") from None
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        text = data.decode("latin-1")  # ISOXML exports are often ISO-8859-1
    if "<?xml" in text[:100] and "encoding" in text[:100]:
        # ElementTree refuses a str that still declares its encoding.
        text = text.split("?>", 1)[1]
    return parse_field(text, str(p))


def load_local_field(
    path: str | Path, part: int | None = None, origin: tuple[float, float] | None = None
) -> LocalField:
    return to_local(read_field(path), part, origin)


def route_latlon(plan: FieldPlan, frame: LocalFrame) -> list[tuple[float, float]]:
    return [frame.to_latlon(x, y) for x, y in plan.waypoints]


def write_route_csv(path: Path, plan: FieldPlan, frame: LocalFrame) -> None:
    """The `lat,lon` CSV that `altar mcc route send` reads (1e-9 degrees ≈ 0.1 mm)."""
    lines = ["lat,lon"] + [f"{lat:.9f},{lon:.9f}" for lat, lon in route_latlon(plan, frame)]
    path.write_text("\n".join(lines) + "\n", encoding="ascii")


def _lonlat(frame: LocalFrame, pts: object) -> list[list[float]]:
    out = []
    for x, y in pts:  # type: ignore[attr-defined]
        lat, lon = frame.to_latlon(float(x), float(y))
        out.append([round(lon, 9), round(lat, 9)])
    return out


def plan_geojson(plan: FieldPlan, frame: LocalFrame) -> dict[str, object]:
    """The route (one LineString per segment, with its kind), rows, headland rings, boundary."""
    feats: list[dict[str, object]] = []
    poly = plan.field
    feats.append(
        {
            "type": "Feature",
            "properties": {"role": "boundary"},
            "geometry": {
                "type": "Polygon",
                "coordinates": [_lonlat(frame, poly.exterior.coords)]
                + [_lonlat(frame, r.coords) for r in poly.interiors],
            },
        }
    )
    for ring in plan.headlands:
        feats.append(
            {
                "type": "Feature",
                "properties": {"role": "headland"},
                "geometry": {"type": "LineString", "coordinates": _lonlat(frame, ring)},
            }
        )
    w = plan.waypoints
    for i, kind in enumerate(plan.kinds):
        feats.append(
            {
                "type": "Feature",
                "properties": {"role": "route", "segment": i, "kind": kind},
                "geometry": {"type": "LineString", "coordinates": _lonlat(frame, [w[i], w[i + 1]])},
            }
        )
    return {"type": "FeatureCollection", "features": feats}


def write_route_geojson(path: Path, plan: FieldPlan, frame: LocalFrame) -> None:
    path.write_text(json.dumps(plan_geojson(plan, frame)) + "\n", encoding="utf-8")
