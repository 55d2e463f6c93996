"""The dashboard's field work without a browser: files, plan, draft, fence, coverage, refusals."""

from __future__ import annotations

import json

import pytest
from shapely.geometry import Polygon

from altar.dashboard.fieldview import Coverage, FieldError, FieldView, PlanError, PlanForm
from altar.dashboard.link import RobotLink
from altar.dashboard.telemetry import Telemetry
from altar.geo import LocalFrame
from altar.mission.routefile import RouteFileError
from altar.protocol import GuidanceFlag, GuidanceStatus

ORIGIN = (57.0147, 9.986)
FRAME = LocalFrame.at(*ORIGIN)


def _geojson(pts):
    coords = [[lon, lat] for lat, lon in (FRAME.to_latlon(x, y) for x, y in [*pts, pts[0]])]
    return json.dumps({"type": "Polygon", "coordinates": [coords]})


FIELD = _geojson([(0, 0), (24, 0), (24, 10), (0, 10)])


def test_a_field_loads_in_the_map_frame_and_plans_into_a_draft():
    v = FieldView()
    first = v.load_field(FIELD, "f.geojson", FRAME)
    assert first == ORIGIN and v.field is not None and v.field.area == pytest.approx(240, rel=1e-6)
    msg = v.message(FRAME)
    assert [0.0, 0.0] in msg["field"][0]["exterior"] and msg["rows"] == []
    plan = v.plan_field(PlanForm.parse({"width": "4", "angle": "90", "pattern": "boustrophedon"}))
    v.set_plan(plan)
    msg = v.message(FRAME)
    assert msg["summary"]["rows"] == len(plan.rows) >= 1 and msg["headlands"]
    assert len(msg["draft"]["points"]) == len(plan.waypoints) and msg["draft"]["source"] == "plan"
    # The robot holding the plan's route: its segment kinds say what is worked.
    assert v.working_kinds(list(plan.waypoints)) == plan.kinds
    assert v.working_kinds(list(plan.waypoints)[:-1]) is None


def test_bad_inputs_are_named_and_change_nothing():
    v = FieldView()
    with pytest.raises(PlanError, match="load a field file first"):
        v.plan_field(PlanForm(2.0))
    with pytest.raises(FieldError):
        v.load_field("POLYGON ((0 0, 1 1, 1 0, 0 1, 0 0))", "bowtie.wkt", FRAME)
    assert v.field is None
    with pytest.raises(PlanError, match="width 'wide' is not a number"):
        PlanForm.parse({"width": "wide"})
    with pytest.raises(RouteFileError, match="line 2"):
        v.load_route("lat,lon\n57.0,x\n", "r.csv", FRAME)
    assert v.draft == []


def test_coverage_sweeps_the_working_poses_only():
    field = Polygon([(0, 0), (20, 0), (20, 4), (0, 4)])
    c = Coverage(4.0, field)
    for i in range(11):
        c.pose(float(i), 2.0, working=True)  # 10 m of a 4 m strip: half the field
    first = c.take_new()
    assert first and c.figures()["ratio"] == pytest.approx(0.5, abs=1e-6)
    for i in range(11, 20):
        c.pose(float(i), 2.0, working=False)  # a turn: not worked
    assert c.take_new() == [] and c.figures()["ratio"] == pytest.approx(0.5, abs=1e-6)
    c.pose(19.0, 2.0, working=True)
    c.pose(20.0, 2.0, working=True)
    c.full()  # a new page's snapshot commits nothing…
    assert c.take_new()  # …the other pages still get the strip
    assert c.figures()["ratio"] == pytest.approx(0.55, abs=1e-6)


def test_editing_the_route_is_refused_while_the_robot_drives_it():
    t = Telemetry(ORIGIN)
    link = RobotLink("127.0.0.1", 1, t, lambda m: None)
    assert link.driving_refusal() is None
    t.apply(GuidanceStatus(1, GuidanceFlag.ROUTE_ACTIVE, 0, 0.0, 5.0), 0.0)
    assert "driving this route in auto" in (link.driving_refusal() or "")
    t.set_route([ORIGIN, FRAME.to_latlon(10, 0)])
    t.apply(GuidanceStatus(1, GuidanceFlag.ROUTE_ACTIVE, 0, 0.0, 5.0), 0.1)
    assert not t.route_complete
    t.apply(GuidanceStatus(1, 0, 0xFFFF, 0.0, 0.0), 0.2)  # bit2 cleared in auto
    assert t.route_complete and link.driving_refusal() is None


def test_dashboard_cli_names_bad_field_options(tmp_path, capsys):
    from altar.cli import main

    assert main(["dashboard", "--robot", "127.0.0.1:1", "--field", str(tmp_path / "no.kml")]) == 2
    assert "--field" in capsys.readouterr().err
    assert main(["dashboard", "--robot", "127.0.0.1:1", "--geofence-margin", "1"]) == 2
    assert "needs --geofence FIELD" in capsys.readouterr().err
    assert main(["dashboard", "--robot", "127.0.0.1:1", "--geofence", str(tmp_path / "x")]) == 2
    assert "cannot read field file" in capsys.readouterr().err
