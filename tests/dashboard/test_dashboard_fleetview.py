"""The fleet view's plain data: robot arguments, colours, the list's rows, which robot a command
is for, the fleet Abort's answer, and coverage painted by robot (no I/O, no browser)."""

from __future__ import annotations

import json
import re

import pytest
from hypothesis import given
from hypothesis import strategies as st

from altar.dashboard.fieldview import FieldView, PlanForm
from altar.dashboard.fleetview import (
    PALETTE,
    ErrorTally,
    FleetCoverage,
    RobotSpec,
    check_fleet,
    fleet_abort_reply,
    parse_robot,
    resolve_target,
    robot_colour,
    robot_row,
    robot_state,
    working_mask,
)
from altar.geo import LocalFrame

FRAME = LocalFrame.at(57.0147, 9.986)


def _plan(w: float = 40.0, h: float = 20.0, width: float = 4.0):
    pts = [(0, 0), (w, 0), (w, h), (0, h)]
    coords = [[lon, lat] for lat, lon in (FRAME.to_latlon(x, y) for x, y in [*pts, pts[0]])]
    v = FieldView()
    v.load_field(json.dumps({"type": "Polygon", "coordinates": [coords]}), "f.geojson", FRAME)
    plan = v.plan_field(PlanForm(width_m=width, angle_deg=0.0, pattern="boustrophedon"))
    return v.field, plan


def test_robot_arguments_parse_with_or_without_a_name():
    assert parse_robot("a=127.0.0.1:7310") == RobotSpec("a", "127.0.0.1", 7310)
    assert parse_robot("127.0.0.1:7310") == RobotSpec("127.0.0.1:7310", "127.0.0.1", 7310)
    six = parse_robot("r-2=[::1]:7311")
    assert (six.name, six.host, six.port, six.address) == ("r-2", "::1", 7311, "[::1]:7311")
    for bad in ("nowhere", "a=host", "a=host:0", "a=host:99999", "=host:1", "a b=host:1"):
        with pytest.raises(ValueError, match=re.escape(repr(bad))):
            parse_robot(bad)
    with pytest.raises(ValueError, match="'a' is given twice"):
        check_fleet([parse_robot("a=h:1"), parse_robot("a=h:2")])
    with pytest.raises(ValueError, match="at least one"):
        check_fleet([])


def test_colours_are_distinct_hex_and_the_first_is_the_single_robots_green():
    colours = [robot_colour(i) for i in range(24)]
    assert colours[0] == "#16a34a" and colours[: len(PALETTE)] == list(PALETTE)
    assert all(re.fullmatch(r"#[0-9a-f]{6}", c) for c in colours)
    assert len(set(colours)) == len(colours)
    with pytest.raises(ValueError):
        robot_colour(-1)


def test_a_command_goes_to_the_robot_it_names_or_the_only_one():
    assert resolve_target({}, ["solo"]) == "solo"
    assert resolve_target({"robot_id": "b"}, ["a", "b"]) == "b"
    with pytest.raises(ValueError, match=r"which robot\? .*robots: a, b"):
        resolve_target({}, ["a", "b"])
    with pytest.raises(ValueError, match="no robot 'c' here"):
        resolve_target({"robot_id": "c"}, ["a", "b"])
    with pytest.raises(ValueError, match="no robot 3"):
        resolve_target({"robot_id": 3}, ["a", "b"])


def _guidance(**kw):
    g = {
        "mode_name": "manual",
        "safety_stop": False,
        "route_complete": False,
        "route_active": False,
        "segment": None,
        "holds_control": True,
    }
    return {**g, **kw}


def test_the_robot_lists_row_says_mode_state_link_and_errors():
    assert robot_state(None) == "no status yet"
    assert robot_state(_guidance()) == "standing by"
    assert robot_state(_guidance(mode_name="auto", route_active=True, segment=2)) == (
        "driving segment 3"
    )
    assert robot_state(_guidance(mode_name="auto", route_complete=True)) == "route complete"
    assert robot_state(_guidance(mode_name="calibrate")) == "calibrating"
    assert robot_state(_guidance(mode_name="auto", safety_stop=True)) == "SAFETY STOP"
    errors = ErrorTally(keep=2)
    for code in (1, 2, 0x0A):
        errors.add(code, f"error {code}", float(code))
    assert errors.count == 3 and [e.code for e in errors.latest] == [2, 0x0A]
    spec = RobotSpec("b", "127.0.0.1", 7311)
    link = {"state": "connected", "reason": ""}
    row = robot_row(spec, "#7c3aed", link, {"guidance": _guidance()}, errors, 4, 12.345)
    assert row == {
        "robot_id": "b",
        "colour": "#7c3aed",
        "address": "127.0.0.1:7311",
        "link": "connected",
        "link_reason": "",
        "mode": "manual",
        "holds_control": True,
        "state": "standing by",
        "route_points": 4,
        "errors": 3,
        "last_error": "error 10 (0x0A)",
        "covered_m2": 12.3,
    }
    lost = robot_row(spec, "#7c3aed", {"state": "lost", "reason": "x"}, {}, ErrorTally(), 0, None)
    assert (lost["link"], lost["mode"], lost["state"], lost["errors"]) == ("lost", None, "–", 0)


def test_the_fleet_abort_says_which_robot_accepted():
    ok = {"ok": True, "text": "accepted"}
    one = fleet_abort_reply([("solo", ok)])
    assert one["ok"] and one["text"] == "accepted" and one["cmd"] == "fleet_abort"
    all_ok = fleet_abort_reply([("a", ok), ("b", ok), ("c", ok)])
    assert all_ok["ok"] and all_ok["text"] == "accepted by all 3 robots (a, b, c)"
    assert [p["robot_id"] for p in all_ok["per_robot"]] == ["a", "b", "c"]
    lost = {"ok": False, "text": "no link to the robot (h:1): lost"}
    part = fleet_abort_reply([("a", ok), ("b", lost), ("c", ok)])
    assert not part["ok"]
    assert part["text"] == (
        "NOT accepted by b: no link to the robot (h:1): lost (accepted by 2 of 3)"
    )
    assert [p["ok"] for p in part["per_robot"]] == [True, False, True]


def test_working_segments_of_the_whole_plan_a_share_of_it_and_another_route():
    _, plan = _plan()
    assert working_mask(list(plan.waypoints), plan) == tuple(
        k in ("row", "headland") for k in plan.kinds
    )
    r0 = next(i for i, k in enumerate(plan.kinds) if k == "row")
    a, b = plan.waypoints[r0], plan.waypoints[r0 + 1]
    c, d = plan.waypoints[r0 + 2], plan.waypoints[r0 + 3]  # the turn b → c, the next row c → d
    assert plan.kinds[r0 + 1] == "turn" and plan.kinds[r0 + 2] == "row"
    mid = ((a[0] + b[0]) / 2, (a[1] + b[1]) / 2)
    # As the supervisor sends a share: from the robot's start, half a row, the turn, a row.
    share = [(-5.0, -5.0), mid, b, c, d]
    assert working_mask(share, plan) == (False, True, False, True)
    # A row run on past its end (as the supervisor does, by up to half a width) is still work;
    # a segment crossing the rows is not.
    run_on = (a[0], a[1] - 0.5 * plan.width_m if a[1] < b[1] else a[1] + 0.5 * plan.width_m)
    across = (b[0] + 2.0 * plan.width_m, b[1] - 2.0 if b[1] > a[1] else b[1] + 2.0)
    assert working_mask([run_on, b, across], plan) == (True, False)
    # A route that has nothing to do with the plan is all work (as the single-robot view had it).
    assert working_mask([(-5.0, -5.0), (-9.0, -5.0), (-9.0, -9.0)], plan) == (True, True)
    assert working_mask([(1.0, 1.0)], plan) == ()


@given(st.floats(0.05, 0.95), st.floats(-0.15, 0.15))
def test_a_point_anywhere_along_a_row_keeps_its_segment_working(f, off):
    _, plan = _plan()
    r0 = plan.kinds.index("row")
    (ax, ay), (bx, by) = plan.waypoints[r0], plan.waypoints[r0 + 1]
    p = (ax + f * (bx - ax) + off * 0.5, ay + f * (by - ay))  # within ON_PLAN_M across
    assert working_mask([(ax, ay), p, (bx, by)], plan) == (True, True)


def test_coverage_is_painted_per_robot_in_its_colour_and_summed_for_the_team():
    field, plan = _plan()
    fc = FleetCoverage(["a", "b"], ["#16a34a", "#7c3aed"])
    none = fc.messages(full=True)
    assert [(m["robot_id"], m["width_m"], m["reset"]) for m in none] == [
        ("a", None, True),
        ("b", None, True),
    ]
    assert fc.messages(full=False) == []
    fc.set_plan(plan, field)
    r0 = plan.kinds.index("row")
    a, b = plan.waypoints[r0], plan.waypoints[r0 + 1]
    c = plan.waypoints[r0 + 2]
    fc.set_route("a", [a, b])  # a works a row
    fc.set_route("b", [a, b, c])  # b drives the turn after that row: no work
    n = 20
    for i in range(n + 1):
        f = i / n
        fc.pose("a", a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]), 0)
        fc.pose("b", b[0] + f * (c[0] - b[0]), b[1] + f * (c[1] - b[1]), 1)
    fc.pose("a", b[0], b[1], None)  # out of auto: the pass ends
    new = fc.messages(full=False)
    assert [m["robot_id"] for m in new] == ["a"] and new[0]["colour"] == "#16a34a"
    row_m2 = plan.width_m * abs(b[1] - a[1])
    assert new[0]["covered_m2"] == pytest.approx(row_m2, rel=1e-3)
    assert new[0]["team"]["ratio"] == pytest.approx(row_m2 / field.area, rel=1e-3)
    assert fc.covered_m2("b") == 0.0
    # b works the same row again: the team's area is the union, not the sum.
    fc.set_route("b", [a, b])
    for i in range(n + 1):
        f = i / n
        fc.pose("b", a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]), 0)
    fc.pose("b", b[0], b[1], None)
    full = fc.messages(full=True)
    assert [m["colour"] for m in full] == ["#16a34a", "#7c3aed"]
    assert all(m["polygons"] and m["reset"] for m in full)
    assert full[1]["covered_m2"] == pytest.approx(row_m2, rel=1e-3)
    assert full[0]["team"]["covered_m2"] == pytest.approx(row_m2, rel=1e-3)
    fc.reset("b")
    assert fc.covered_m2("b") == 0.0 and fc.covered_m2("a") == pytest.approx(row_m2, rel=1e-3)


def test_the_supervisors_shares_are_recognised_as_work():
    """Routes as `altar fleet run` sends them (the supervisor's grants, driven by the ideal team
    of tests/fleet): every row and headland piece is seen as work; what else is, is a transit
    the supervisor sends along worked rows or passes (the protocol carries no segment kinds)."""
    import importlib.util
    import math
    from pathlib import Path

    from shapely.geometry import box

    from altar.field.plan import PlanRequest, plan_field
    from altar.fleet.supervisor import Supervisor
    from altar.vehicle.params import ROBUROC4

    path = Path(__file__).resolve().parents[1] / "fleet" / "kinematic.py"
    spec = importlib.util.spec_from_file_location("fleet_kinematic", path)
    assert spec is not None and spec.loader is not None
    kinematic = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(kinematic)
    plan = plan_field(box(0.0, 0.0, 80.0, 24.0), PlanRequest(3.0, angle_deg=90.0), ROBUROC4)
    for n in (2, 3):
        names = [f"r{i}" for i in range(n)]
        sup = Supervisor(plan, names, ROBUROC4)
        starts = [sup.default_start(k) for k in range(n)]
        assert kinematic.run_team(sup, names, starts, speed_mps=2.5, dt=0.5)["finished"]
        worked = 0.0
        for name in names:
            r = sup.robots[name]
            pts, kinds = list(r.path.points[: r.sent]), list(r.path.kinds[: r.sent - 1])
            mask = working_mask(pts, plan)
            for i, (kind, work) in enumerate(zip(kinds, mask, strict=True)):
                if kind in ("row", "headland"):
                    assert work, (n, name, i, kind)
                    worked += math.dist(pts[i], pts[i + 1])
                elif work:
                    assert kind == "transit", (n, name, i, kind)
        assert worked >= 0.99 * sum(
            math.dist(plan.waypoints[i], plan.waypoints[i + 1])
            for i, k in enumerate(plan.kinds)
            if k in ("row", "headland")
        )


def test_robots_share_one_map_frame_fixed_by_whichever_reports_first():
    from altar.dashboard.telemetry import MapFrame, Telemetry
    from altar.protocol import PoseStatus

    shared = MapFrame()
    a, b = Telemetry(map_frame=shared), Telemetry(map_frame=shared)
    lat, lon = FRAME.to_latlon(10.0, 5.0)
    b.apply(PoseStatus(lat, lon, 0.0, 0.0, 3, 12), 0.0)  # b reports first: its pose is the origin
    lat, lon = FRAME.to_latlon(16.0, 5.0)
    a.apply(PoseStatus(lat, lon, 0.0, 0.0, 3, 12), 0.1)
    assert a.frame is b.frame is shared.frame and shared.frame is not None
    assert a.live_message(0.2)["pose"]["x"] == pytest.approx(6.0, abs=1e-3)
    assert b.live_message(0.2)["pose"]["x"] == pytest.approx(0.0, abs=1e-3)
    assert Telemetry(origin=(57.0, 10.0)).frame is not None  # alone, as before
