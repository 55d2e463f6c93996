"""A field file as the robot's geofence: margin, holes as keep-out areas, configuration."""

from __future__ import annotations

import asyncio
from pathlib import Path

import pytest
from shapely.geometry import Polygon

from altar.cli import main
from altar.field.boundary import FieldError
from altar.field.fence import DEFAULT_GEOFENCE_MARGIN_M, fence_rings
from altar.fieldwork.fence import load_geofence
from altar.geo import LocalFrame
from altar.runtime.config import ConfigError, parse_robot_config
from altar.runtime.inprocess import InProcessRobot
from altar.runtime.planner_node import PlannerConfig
from altar.runtime.runtime import RuntimeConfig
from altar.sim.scenario import parse_scenario

DATA = Path(__file__).parent / "data"
FIELDS = Path("/work/shared/fields")
ORIGIN = (57.0147, 9.986)


def _holed_field(path: Path) -> Path:
    """A 60 m × 20 m field with a 4 m square obstacle at x 28..32, as GeoJSON."""
    f = LocalFrame.at(*ORIGIN)

    def ring(pts):
        out = [list(reversed(f.to_latlon(x, y))) for x, y in pts]
        return [*out, out[0]]

    shell = ring([(-5, -10), (55, -10), (55, 10), (-5, 10)])
    hole = ring([(28, -2), (32, -2), (32, 2), (28, 2)])
    path.write_text(
        '{"type": "Polygon", "coordinates": ' + str([shell, hole]) + "}", encoding="utf-8"
    )
    return path


def test_margin_grows_the_field_and_shrinks_its_holes():
    field = Polygon(
        [(0, 0), (100, 0), (100, 50), (0, 50)], [[(40, 20), (50, 20), (50, 30), (40, 30)]]
    )
    ext, holes = fence_rings(field, 0.5)
    outer = Polygon(ext)
    # Grown by 0.5 m (round corners): 100×50 plus the perimeter's strip plus the quarter arcs.
    assert outer.area == pytest.approx(5000 + 300 * 0.5 + 3.14 * 0.25, abs=0.1)
    assert len(holes) == 1 and Polygon(holes[0]).area == pytest.approx(9.0 * 9.0, abs=1e-6)
    # Negative: the centre must stay inside; the hole grows.
    ext, holes = fence_rings(field, -1.0)
    assert Polygon(ext).area == pytest.approx(98 * 48, abs=1e-6)
    assert Polygon(holes[0]).area == pytest.approx(100 + 40 + 3.14, abs=0.1)
    with pytest.raises(FieldError, match="leaves no area"):
        fence_rings(field, -30.0)


def test_a_hole_narrower_than_twice_the_margin_is_kept_whole():
    field = Polygon(
        [(0, 0), (100, 0), (100, 50), (0, 50)], [[(40, 20), (40.6, 20), (40.6, 20.6), (40, 20.6)]]
    )
    _, holes = fence_rings(field, DEFAULT_GEOFENCE_MARGIN_M)
    assert len(holes) == 1 and Polygon(holes[0]).area == pytest.approx(0.36)


@pytest.mark.parametrize("name", ["ee_field_130.wkt", "us_iowa_two_cells.geojson"])
def test_any_field_file_loads_as_a_fence(name):
    if name.startswith("us_"):
        fence = load_geofence(DATA / name, part=1)
    else:
        fence = load_geofence(DATA / name)
        assert len(fence.holes) == 3  # the Estonian parcel's three holes
    assert len(fence.exterior) >= 3 and fence.margin_m == DEFAULT_GEOFENCE_MARGIN_M
    with pytest.raises(FieldError, match="--part"):
        load_geofence(DATA / "us_iowa_two_cells.geojson")


def test_robot_toml_takes_a_field_file(tmp_path):
    _holed_field(tmp_path / "field.geojson")
    cfg = parse_robot_config(
        {
            "mission": {"geofence": "field.geojson", "geofence_margin_m": 1.0},
            "vehicle": {"antenna_m": [0.0, 0.0]},
            "gps": {"port": "/dev/null"},
            "compass": {"port": "/dev/null"},
        },
        "robot.toml",
        tmp_path,
    )
    p = cfg.runtime.planner
    assert len(p.geofence_holes) == 1 and p.origin == p.geofence[0]
    with pytest.raises(ConfigError, match="field file only"):
        parse_robot_config(
            {"mission": {"geofence": [[57, 9], [57.1, 9], [57, 9.1]], "geofence_part": 1}},
            "robot.toml",
            tmp_path,
        )
    with pytest.raises(ConfigError, match="cannot read field file"):
        parse_robot_config({"mission": {"geofence": "nope.kml"}}, "robot.toml", tmp_path)


def test_altar_robot_refuses_a_bad_geofence_in_one_line(tmp_path, capsys):
    assert main(["robot", "--geofence", str(tmp_path / "none.wkt")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cannot read field file" in err[0]
    assert main(["robot", "--geofence-margin", "1"]) == 2
    assert "need --geofence FIELD" in capsys.readouterr().err


def test_waypoints_in_a_hole_are_refused_and_driving_into_it_stops(tmp_path, capsys):
    """Item 6 end to end: `altar mcc run` over a fence with a hole — the waypoint inside the
    hole is refused (0x03), and a route through it stops the robot at the hole (exit 3, 0x08)."""
    fence = load_geofence(_holed_field(tmp_path / "field.geojson"), 0.5)
    sc = parse_scenario(
        {
            "origin": {"lat": ORIGIN[0], "lon": ORIGIN[1]},
            "waypoints": [[0, 0], [50, 0]],
            "controller": "helmsman",
        }
    )
    planner = PlannerConfig(origin=ORIGIN, geofence=fence.exterior, geofence_holes=fence.holes)
    frame = LocalFrame.at(*ORIGIN)

    def route(path, pts):
        lines = ["lat,lon"] + [",".join(map(repr, frame.to_latlon(x, y))) for x, y in pts]
        path.write_text("\n".join(lines) + "\n", encoding="utf-8")
        return str(path)

    inside_hole = route(tmp_path / "a.csv", [(0, 0), (30, 0), (50, 0)])
    through_hole = route(tmp_path / "b.csv", [(0, 0), (50, 0)])

    async def go():
        async with InProcessRobot(sc, time_scale=10.0, config=RuntimeConfig(planner=planner)) as r:
            port = ["mcc", "--port", str(r.port), "--timeout", "3", "run"]
            first = await asyncio.to_thread(main, [*port, inside_hole])
            second = await asyncio.to_thread(main, [*port, through_hole])
            x = r.world.state.x_m
            detail = r.runtime.controller.chain.stop_detail
        return first, second, x, detail

    first, second, x, detail = asyncio.run(go())
    err = capsys.readouterr().err
    assert first == 1 and "waypoint 2" in err and "0x03" in err
    assert second == 3 and "0x08 safety stop taken" in err
    assert detail == "entered a keep-out area of the geofence"
    assert 28.0 + 0.5 < x < 28.0 + 0.5 + 1.5  # stopped at the shrunk hole's edge
