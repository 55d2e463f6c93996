"""WGS-84 ⇄ UTM ⇄ local ENU frame, one UTM zone per mission.

The zone is chosen once, from the mission origin (with the Norway 32V and Svalbard 31X–37X
exceptions), and kept for every point of the mission, so a route that crosses a zone boundary stays
in one continuous grid. The local frame is the UTM grid around the origin, turned by the grid
convergence and divided by the point scale factor at the origin, so that its axes are true east and
true north in metres: compass and GPS headings (from true north) convert to it without a grid
correction.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

from pyproj import Geod, Transformer

_GEOD = Geod(ellps="WGS84")

#: The UTM domain (latitudes outside it belong to UPS).
MIN_UTM_LAT_DEG = -80.0
MAX_UTM_LAT_DEG = 84.0


class GeoError(ValueError):
    """A coordinate outside the domain this module converts (the message names the value)."""


def _check_latlon(lat_deg: float, lon_deg: float) -> None:
    if not (math.isfinite(lat_deg) and MIN_UTM_LAT_DEG <= lat_deg <= MAX_UTM_LAT_DEG):
        raise GeoError(f"latitude {lat_deg!r} is outside the UTM domain [-80, 84] degrees")
    if not (math.isfinite(lon_deg) and -180.0 <= lon_deg <= 180.0):
        raise GeoError(f"longitude {lon_deg!r} is outside [-180, 180] degrees")


def utm_zone_for(lat_deg: float, lon_deg: float) -> int:
    """UTM zone number of a point, with the 32V (Norway) and X-band (Svalbard) exceptions."""
    _check_latlon(lat_deg, lon_deg)
    lon = lon_deg if lon_deg < 180.0 else -180.0
    zone = int((lon + 180.0) // 6.0) + 1
    if 56.0 <= lat_deg < 64.0 and 3.0 <= lon < 12.0:
        return 32
    if 72.0 <= lat_deg <= 84.0 and 0.0 <= lon < 42.0:
        if lon < 9.0:
            return 31
        if lon < 21.0:
            return 33
        if lon < 33.0:
            return 35
        return 37
    return zone


@dataclass(frozen=True, slots=True)
class UtmPoint:
    """A point in one UTM zone's grid (metres)."""

    zone: int
    hemisphere: str  # "N" or "S"
    easting_m: float
    northing_m: float


@dataclass(frozen=True, slots=True)
class UtmZone:
    """One UTM zone and hemisphere with its transformers built once."""

    zone: int
    hemisphere: str
    _to_grid: Transformer = field(repr=False, compare=False)
    _to_geo: Transformer = field(repr=False, compare=False)

    @staticmethod
    @functools.cache
    def of(zone: int, hemisphere: str) -> UtmZone:
        """The zone, its transformers built once per process (PROJ's set-up is slow)."""
        if not 1 <= zone <= 60:
            raise GeoError(f"UTM zone {zone!r} is not in 1..60")
        if hemisphere not in ("N", "S"):
            raise GeoError(f"hemisphere {hemisphere!r} is not 'N' or 'S'")
        epsg = (32600 if hemisphere == "N" else 32700) + zone
        return UtmZone(
            zone,
            hemisphere,
            Transformer.from_crs("EPSG:4326", f"EPSG:{epsg}", always_xy=True),
            Transformer.from_crs(f"EPSG:{epsg}", "EPSG:4326", always_xy=True),
        )

    @staticmethod
    def for_point(lat_deg: float, lon_deg: float) -> UtmZone:
        return UtmZone.of(utm_zone_for(lat_deg, lon_deg), "N" if lat_deg >= 0.0 else "S")

    def to_utm(self, lat_deg: float, lon_deg: float) -> UtmPoint:
        _check_latlon(lat_deg, lon_deg)
        e, n = self._to_grid.transform(lon_deg, lat_deg)
        return UtmPoint(self.zone, self.hemisphere, float(e), float(n))

    def to_latlon(self, easting_m: float, northing_m: float) -> tuple[float, float]:
        if not (math.isfinite(easting_m) and math.isfinite(northing_m)):
            raise GeoError(f"UTM coordinates ({easting_m!r}, {northing_m!r}) are not finite")
        lon, lat = self._to_geo.transform(easting_m, northing_m)
        if not (math.isfinite(lat) and math.isfinite(lon)):
            # PROJ answers inf far outside the grid instead of raising.
            raise GeoError(
                f"UTM coordinates ({easting_m!r}, {northing_m!r}) are outside zone "
                f"{self.zone}{self.hemisphere}'s grid"
            )
        return float(lat), float(lon)


@dataclass(frozen=True, slots=True)
class LocalFrame:
    """ENU metres around a geodetic origin: x true east, y true north.

    Built on the mission's UTM zone: local = R(−γ)·(utm − utm_origin) / k, with γ the grid
    convergence and k the point scale factor at the origin (both measured numerically here, so no
    sign convention can be got wrong). Within a few km of the origin this matches a tangent plane
    to a few millimetres.
    """

    origin_lat_deg: float
    origin_lon_deg: float
    utm: UtmZone
    _e0: float
    _n0: float
    _cos: float
    _sin: float
    _inv_scale: float

    @staticmethod
    def at(lat_deg: float, lon_deg: float, zone: UtmZone | None = None) -> LocalFrame:
        _check_latlon(lat_deg, lon_deg)
        utm = zone if zone is not None else UtmZone.for_point(lat_deg, lon_deg)
        o = utm.to_utm(lat_deg, lon_deg)
        # A point 100 m true-north of the origin tells the grid's rotation and scale there.
        lon_n, lat_n, _ = _GEOD.fwd(lon_deg, lat_deg, 0.0, 100.0)
        p = utm.to_utm(float(lat_n), float(lon_n))
        de, dn = p.easting_m - o.easting_m, p.northing_m - o.northing_m
        grid_len = math.hypot(de, dn)
        # Rotation taking grid (de, dn) onto true north (0, 1).
        gamma = math.atan2(de, dn)
        return LocalFrame(
            lat_deg,
            lon_deg,
            utm,
            o.easting_m,
            o.northing_m,
            math.cos(gamma),
            math.sin(gamma),
            100.0 / grid_len,
        )

    def utm_to_local(self, easting_m: float, northing_m: float) -> tuple[float, float]:
        de, dn = easting_m - self._e0, northing_m - self._n0
        x = (self._cos * de - self._sin * dn) * self._inv_scale
        y = (self._sin * de + self._cos * dn) * self._inv_scale
        return x, y

    def local_to_utm(self, x_m: float, y_m: float) -> tuple[float, float]:
        de = (self._cos * x_m + self._sin * y_m) / self._inv_scale
        dn = (-self._sin * x_m + self._cos * y_m) / self._inv_scale
        return self._e0 + de, self._n0 + dn

    def to_local(self, lat_deg: float, lon_deg: float) -> tuple[float, float]:
        """Geodetic degrees → local (x east, y north) metres."""
        p = self.utm.to_utm(lat_deg, lon_deg)
        return self.utm_to_local(p.easting_m, p.northing_m)

    def to_latlon(self, x_m: float, y_m: float) -> tuple[float, float]:
        """Local metres → geodetic (lat, lon) degrees."""
        e, n = self.local_to_utm(x_m, y_m)
        return self.utm.to_latlon(e, n)


def compass_deg_to_heading_rad(compass_deg: float) -> float:
    """Degrees clockwise from north → radians counter-clockwise from east, in (−π, π]."""
    return wrap_angle(math.radians(90.0 - compass_deg))


def heading_rad_to_compass_deg(heading_rad: float) -> float:
    """Radians counter-clockwise from east → degrees clockwise from north, in [0, 360)."""
    deg = (90.0 - math.degrees(heading_rad)) % 360.0
    return 0.0 if deg >= 360.0 else deg


def wrap_angle(angle_rad: float) -> float:
    """Wrap an angle to (−π, π]."""
    a = math.fmod(angle_rad, 2.0 * math.pi)
    if a <= -math.pi:
        a += 2.0 * math.pi
    elif a > math.pi:
        a -= 2.0 * math.pi
    return a
