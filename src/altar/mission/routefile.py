"""Route files as `altar mcc route send`, `altar mcc run` and the dashboard read them.

CSV with a `lat,lon` header (other columns ignored), or TOML with `waypoints_geo = [[lat, lon]]`.
"""

from __future__ import annotations

import csv
import math
import tomllib
from collections.abc import Sequence

from altar.protocol.codes import MAX_LAT_DEG, MAX_LON_DEG, MIN_LAT_DEG, MIN_LON_DEG


class RouteFileError(ValueError):
    """A route file that cannot be read: the message names the file, the line and the value."""


def parse_route(text: str, path: str, *, toml: bool = False) -> list[tuple[float, float]]:
    """(lat, lon) pairs from a CSV text (lat,lon header) or TOML (waypoints_geo); `path` names
    the source in the messages. RouteFileError names the line and the bad value."""
    if toml:
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as e:
            raise RouteFileError(f"{path}: {e}") from None
        rows = data.get("waypoints_geo")
        if not isinstance(rows, list):
            raise RouteFileError(f"{path}: no waypoints_geo = [[lat, lon], …] array")
        points = []
        for i, row in enumerate(rows, 1):
            if not (isinstance(row, list) and len(row) == 2):
                raise RouteFileError(f"{path}: waypoints_geo[{i}] = {row!r} is not [lat, lon]")
            points.append(_check_point(f"{path}: waypoints_geo[{i}]", row[0], row[1]))
        return points
    reader = csv.reader(text.splitlines())
    header = next(reader, None)
    names = [h.strip().lower() for h in header or []]
    if "lat" not in names or "lon" not in names:
        raise RouteFileError(
            f"{path}: the first line must be a CSV header with lat and lon columns"
        )
    i_lat, i_lon = names.index("lat"), names.index("lon")
    points = []
    for n, row in enumerate(reader, 2):
        if not row or not "".join(row).strip():
            continue
        if len(row) <= max(i_lat, i_lon):
            raise RouteFileError(f"{path}: line {n}: {','.join(row)!r} lacks lat or lon")
        points.append(_check_point(f"{path}: line {n}", row[i_lat], row[i_lon]))
    return points


def _check_point(where: str, lat: object, lon: object) -> tuple[float, float]:
    try:
        la, lo = float(lat), float(lon)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise RouteFileError(f"{where}: {lat!r}, {lon!r} are not numbers") from None
    if not (math.isfinite(la) and MIN_LAT_DEG <= la <= MAX_LAT_DEG):
        raise RouteFileError(f"{where}: latitude {la!r} is outside [-80, 84]")
    if not (math.isfinite(lo) and MIN_LON_DEG <= lo <= MAX_LON_DEG):
        raise RouteFileError(f"{where}: longitude {lo!r} is outside [-180, 180]")
    return la, lo


def route_csv(points: Sequence[tuple[float, float]]) -> str:
    """The CSV text of a route (1e-9 degrees ≈ 0.1 mm), as `altar field plan --out` writes."""
    return "lat,lon\n" + "".join(f"{lat:.9f},{lon:.9f}\n" for lat, lon in points)
