"""Geodesy: agreement with the `utm` package, round trips, zone rules, the local frame."""

from __future__ import annotations

import itertools
import json
import math

import pytest
import utm
from hypothesis import given, settings
from hypothesis import strategies as st

from altar.cli import main
from altar.geo import (
    GeoError,
    LocalFrame,
    UtmZone,
    compass_deg_to_heading_rad,
    heading_rad_to_compass_deg,
    utm_zone_for,
    wrap_angle,
)


@pytest.mark.parametrize("lat", [-79.0, -45.5, -10.0, -0.5, 0.5, 12.0, 48.0, 57.0147, 70.0, 83.0])
@pytest.mark.parametrize("dlon", [-3.0, -1.3, 0.0, 0.7, 2.99])
@pytest.mark.parametrize("zone", [1, 17, 32, 45, 60])
def test_agrees_with_utm_package_within_2mm_near_the_central_meridian(lat, dlon, zone):
    lon = -183.0 + 6.0 * zone + dlon
    hemisphere = "N" if lat >= 0 else "S"
    ours = UtmZone.of(zone, hemisphere).to_utm(lat, lon)
    e, n, _, _ = utm.from_latlon(lat, lon, force_zone_number=zone, force_northern=lat >= 0)
    assert abs(ours.easting_m - e) <= 0.002
    assert abs(ours.northing_m - n) <= 0.002


@settings(max_examples=200, deadline=None)
@given(st.floats(-80, 84), st.floats(-180, 179.999))
def test_round_trip_below_a_millimetre(lat, lon):
    zone = UtmZone.for_point(lat, lon)
    p = zone.to_utm(lat, lon)
    lat2, lon2 = zone.to_latlon(p.easting_m, p.northing_m)
    back = zone.to_utm(lat2, lon2)
    assert math.hypot(back.easting_m - p.easting_m, back.northing_m - p.northing_m) < 0.001


def test_zone_exceptions_norway_and_svalbard():
    assert utm_zone_for(60.0, 5.0) == 32  # 32V, would be 31
    assert utm_zone_for(55.0, 5.0) == 31
    assert utm_zone_for(78.0, 8.0) == 31
    assert utm_zone_for(78.0, 10.0) == 33
    assert utm_zone_for(78.0, 25.0) == 35
    assert utm_zone_for(78.0, 40.0) == 37
    assert utm_zone_for(57.0147, 9.986) == 32
    assert utm_zone_for(-33.9, 18.4) == 34


def test_southern_hemisphere_uses_false_northing():
    p = UtmZone.for_point(-33.9249, 18.4241).to_utm(-33.9249, 18.4241)
    assert p.hemisphere == "S" and p.zone == 34
    assert 6_000_000 < p.northing_m < 10_000_000


def test_route_across_12E_stays_in_the_mission_zone_and_is_continuous():
    # Zone 32 ends at 12° E; a mission whose origin is in 32 keeps that grid across the boundary.
    frame = LocalFrame.at(55.0, 11.99)
    assert frame.utm.zone == 32
    lats = [55.0] * 41
    lons = [11.99 + 0.0005 * i for i in range(41)]  # crosses 12° E
    pts = [frame.to_local(la, lo) for la, lo in zip(lats, lons, strict=True)]
    steps = [math.hypot(b[0] - a[0], b[1] - a[1]) for a, b in itertools.pairwise(pts)]
    from pyproj import Geod

    _, _, expected = Geod(ellps="WGS84").inv(11.99, 55.0, 11.9905, 55.0)
    # Local distances are true distances: within 2 mm per 32 m step, even 0.01° from the origin.
    assert all(abs(s - expected) < 0.002 for s in steps)
    # Each point maps back to itself across the boundary.
    for (x, y), la, lo in zip(pts, lats, lons, strict=True):
        la2, lo2 = frame.to_latlon(x, y)
        assert abs(la2 - la) < 1e-9 and abs(lo2 - lo) < 1e-9


def test_local_frame_axes_are_true_east_and_north():
    frame = LocalFrame.at(57.0147, 9.9860)
    x, y = frame.to_local(57.0147 + 100 / 111_320, 9.9860)  # ~100 m true north
    assert abs(x) < 0.01 and abs(y - 100.0) < 0.5
    x, y = frame.to_latlon(0.0, 0.0)
    assert abs(x - 57.0147) < 1e-12 and abs(y - 9.9860) < 1e-12
    # Local distances are true distances (scale factor removed) within 1 mm over 100 m.
    from pyproj import Geod

    lon2, lat2, _ = Geod(ellps="WGS84").fwd(9.9860, 57.0147, 37.0, 100.0)
    px, py = frame.to_local(lat2, lon2)
    assert abs(math.hypot(px, py) - 100.0) < 0.001
    assert abs(math.degrees(math.atan2(px, py)) - 37.0) < 0.001


def test_bad_coordinates_name_the_value():
    with pytest.raises(GeoError, match="latitude 85"):
        UtmZone.for_point(85.0, 0.0)
    with pytest.raises(GeoError, match="longitude 190"):
        LocalFrame.at(10.0, 190.0)
    with pytest.raises(GeoError, match="zone 61"):
        UtmZone.of(61, "N")


def test_heading_conventions():
    assert compass_deg_to_heading_rad(90.0) == pytest.approx(0.0)  # east
    assert compass_deg_to_heading_rad(0.0) == pytest.approx(math.pi / 2)  # north
    assert compass_deg_to_heading_rad(270.0) == pytest.approx(math.pi)
    assert heading_rad_to_compass_deg(math.pi / 2) == pytest.approx(0.0)
    assert heading_rad_to_compass_deg(-math.pi / 2) == pytest.approx(180.0)
    assert wrap_angle(math.pi) == pytest.approx(math.pi)
    assert wrap_angle(-math.pi) == pytest.approx(math.pi)
    assert wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)


def test_cli_to_utm_and_back(capsys):
    assert main(["geo", "to-utm", "57.0147", "9.986"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["zone"] == 32 and out["hemisphere"] == "N"
    assert out["easting"] == pytest.approx(559872.5857, abs=1e-3)
    assert out["northing"] == pytest.approx(6319454.4067, abs=1e-3)
    args = ["geo", "to-latlon", "--zone", "32", "--hemisphere", "N"]
    assert main([*args, str(out["easting"]), str(out["northing"])]) == 0
    back = json.loads(capsys.readouterr().out)
    assert back["lat"] == pytest.approx(57.0147, abs=1e-9)
    assert back["lon"] == pytest.approx(9.986, abs=1e-9)
    assert main(["geo", "to-utm", "91", "0"]) == 2
    assert "latitude 91" in capsys.readouterr().err
