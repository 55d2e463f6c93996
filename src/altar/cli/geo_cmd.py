"""`altar geo`: WGS-84 ⇄ UTM conversions on the command line."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from altar.cli.argtypes import float_in, int_in
from altar.geo import GeoError, UtmZone

#: The UTM grid: eastings around the 500 km false easting, northings from the equator (north)
#: or from the 10 000 km false northing (south). Outside it the inverse projection is no point.
EASTING_RANGE_M = (0.0, 1_000_000.0)
NORTHING_RANGE_M = (0.0, 10_000_000.0)


def register(sub: Any) -> None:
    p = sub.add_parser("geo", help="convert between WGS-84 and UTM")
    gsub = p.add_subparsers(dest="geo_command", metavar="CONVERSION", required=True)

    to_utm = gsub.add_parser(
        "to-utm", help="LAT LON (decimal degrees) → zone, hemisphere, easting, northing"
    )
    # Plain floats: altar.geo names the UTM domain ([-80, 84] degrees) for a point outside it.
    to_utm.add_argument("lat", type=float, help="latitude, decimal degrees, north positive")
    to_utm.add_argument("lon", type=float, help="longitude, decimal degrees, east positive")
    to_utm.add_argument(
        "--zone",
        type=int_in(1, 60, "UTM zone"),
        help="force this zone (default: the point's own, with 32V/X rules)",
    )
    to_utm.set_defaults(func=_to_utm)

    to_ll = gsub.add_parser("to-latlon", help="EASTING NORTHING in a zone → lat, lon")
    to_ll.add_argument(
        "--zone", type=int_in(1, 60, "UTM zone"), required=True, help="UTM zone number 1..60"
    )
    to_ll.add_argument("--hemisphere", choices=("N", "S"), required=True)
    to_ll.add_argument(
        "easting",
        type=float_in(*EASTING_RANGE_M, "UTM easting, m"),
        help="metres, 0..1000000 (500000 on the zone's central meridian)",
    )
    to_ll.add_argument(
        "northing",
        type=float_in(*NORTHING_RANGE_M, "UTM northing, m"),
        help="metres, 0..10000000 (southern hemisphere: with the 10000000 false northing)",
    )
    to_ll.set_defaults(func=_to_latlon)


def _to_utm(args: argparse.Namespace) -> int:
    try:
        if args.zone is not None:
            zone = UtmZone.of(args.zone, "N" if args.lat >= 0 else "S")
        else:
            zone = UtmZone.for_point(args.lat, args.lon)
        p = zone.to_utm(args.lat, args.lon)
    except GeoError as e:
        print(f"altar geo: {e}", file=sys.stderr)
        return 2
    out = {
        "zone": p.zone,
        "hemisphere": p.hemisphere,
        "easting": p.easting_m,
        "northing": p.northing_m,
    }
    print(json.dumps(out))
    return 0


def _to_latlon(args: argparse.Namespace) -> int:
    try:
        lat, lon = UtmZone.of(args.zone, args.hemisphere).to_latlon(args.easting, args.northing)
    except GeoError as e:
        print(f"altar geo: {e}", file=sys.stderr)
        return 2
    print(json.dumps({"lat": lat, "lon": lon}))
    return 0
