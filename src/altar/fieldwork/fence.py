"""`--geofence FIELD`: any field file as the robot's geofence, in WGS-84 for its configuration."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from altar.field.fence import DEFAULT_GEOFENCE_MARGIN_M, fence_rings
from altar.fieldwork.files import load_local_field

LatLon = tuple[float, float]


@dataclass(frozen=True, slots=True)
class Geofence:
    """The fence as the robot's configuration holds it: (lat, lon) rings, margin applied."""

    exterior: tuple[LatLon, ...]
    holes: tuple[tuple[LatLon, ...], ...]
    source: str
    margin_m: float


def load_geofence(
    path: str | Path, margin_m: float = DEFAULT_GEOFENCE_MARGIN_M, part: int | None = None
) -> Geofence:
    """Read a field file (GeoJSON, KML, WKT, ISOXML) into a geofence; FieldError if bad."""
    field = load_local_field(path, part)
    exterior, holes = fence_rings(field.polygon, margin_m)
    to_latlon = field.frame.to_latlon
    return Geofence(
        tuple(to_latlon(x, y) for x, y in exterior),
        tuple(tuple(to_latlon(x, y) for x, y in h) for h in holes),
        str(path),
        margin_m,
    )
