"""The fleet supervisor as an MCC, sans-IO (altar.fleet.mcc.FleetMcc): fed an ideal team over the
protocol's terms (lat/lon Pose and Guidance statuses, system errors, refusals), it drives the
field to the end, puts down robots out of the work, and ends with the right exit code."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from altar.field.plan import PlanRequest, plan_field
from altar.fieldwork.files import load_local_field
from altar.fleet.mcc import (
    EXIT_ABORTED,
    EXIT_DONE,
    EXIT_UNFINISHED,
    OP_ABORT,
    OP_ADD,
    OP_AUTO,
    FleetMcc,
    FleetRunParams,
    Send,
)
from altar.fleet.path import advance_along
from altar.protocol.codes import GuidanceFlag, Mode
from altar.vehicle.params import ROBUROC4

STRIP = Path(__file__).parents[1] / "field" / "data" / "strip.geojson"
FLAGS = GuidanceFlag.RTK_FIXED | GuidanceFlag.HEADING_CALIBRATED
XY = tuple[float, float]


@pytest.fixture(scope="module")
def field():  # type: ignore[no-untyped-def]
    local = load_local_field(STRIP)
    plan = plan_field(local.polygon, PlanRequest(width_m=3.0, angle_deg=90.0), ROBUROC4)
    return local, plan


class Robot:
    """Follows its waypoints exactly at a fixed speed; stands at the last one (mode stays 1)."""

    def __init__(self, start: XY, speed_mps: float = 2.0) -> None:
        self.pos = start
        self.route: list[XY] = []
        self.cursor = 0
        self.mode = int(Mode.MANUAL)
        self.v = 0.0
        self.speed = speed_mps
        self.stopped = False

    def step(self, dt: float) -> None:
        left = self.speed * dt if self.mode == Mode.AUTO and not self.stopped else 0.0
        self.pos, self.cursor, moved = advance_along(self.pos, self.route, self.cursor, left)
        self.v = moved / dt


def drive(
    m: FleetMcc,
    robots: dict[str, Robot],
    frame,  # type: ignore[no-untyped-def]
    *,
    until_s: float = 3000.0,
    events=None,  # type: ignore[no-untyped-def]
    dt: float = 0.1,
) -> list[Send]:
    """Tick the machine at 10 Hz against the ideal robots; every Send it made, in order."""
    sent: list[Send] = []
    t = 0.0
    while m.ending is None and t < until_s:
        if events is not None:
            events(t, m, robots)
        for name, r in robots.items():
            lat, lon = frame.to_latlon(*r.pos)
            m.pose(name, t, lat, lon, r.v)
            m.guidance(name, t, r.mode, FLAGS | (GuidanceFlag.SAFETY_STOP if r.stopped else 0))
        for s in m.tick(t):
            sent.append(s)
            r = robots[s.robot]
            if s.op == OP_ADD:
                r.route.append(frame.to_local(s.lat_deg, s.lon_deg))
            elif s.op == OP_AUTO:
                r.mode = int(Mode.AUTO)
                m.auto_accepted(s.robot, t)
            elif s.op == OP_ABORT:
                r.mode = int(Mode.MANUAL)
        for r in robots.values():
            r.step(dt)
        t += dt
    return sent


def _team(field, names: list[str]) -> tuple[FleetMcc, dict[str, Robot]]:  # type: ignore[no-untyped-def]
    local, plan = field
    m = FleetMcc(plan, names, ROBUROC4, local.frame)
    # Where the world would put them: the supervisor's default starts (given in reverse, so the
    # machine must match robots to arcs by where they stand, not by the order of the names).
    from altar.fleet.supervisor import Supervisor

    probe = Supervisor(plan, names, ROBUROC4)
    starts = [probe.default_start(k) for k in range(len(names))]
    robots = {n: Robot(s) for n, s in zip(names, reversed(starts), strict=True)}
    return m, robots


def test_an_ideal_team_is_driven_to_the_end_of_the_field_over_the_protocol(field) -> None:  # type: ignore[no-untyped-def]
    local, plan = field
    m, robots = _team(field, ["a", "b"])
    sent = drive(m, robots, local.frame)
    assert m.ending is not None and m.ending.code == EXIT_DONE, m.ending
    rep = {r.name: r for r in m.robots()}
    assert sum(r.rows for r in rep.values()) == len(plan.rows)
    assert all(r.rows > 0 and r.finished and r.down is None for r in rep.values())
    # Each robot: its own start first, then Set mode 1 once, after its first waypoints.
    for name, r in robots.items():
        mine = [s for s in sent if s.robot == name]
        assert [s.op for s in mine].count(OP_AUTO) == 1
        assert mine[0].op == OP_ADD and mine[-1].op == OP_ADD
        assert math.dist(local.frame.to_local(mine[0].lat_deg, mine[0].lon_deg), r.route[0]) < 1e-6
        assert len(r.route) == rep[name].waypoints_sent
    assert not any(s.op == OP_ABORT for s in sent)
    assert f"rows {len(plan.rows)}/{len(plan.rows)}" in m.progress_line(m.ending.t_s)


def test_a_robot_in_a_failsafe_stop_is_down_and_the_others_finish_its_rows(field) -> None:  # type: ignore[no-untyped-def]
    local, plan = field
    m, robots = _team(field, ["a", "b", "c"])

    def events(t: float, m: FleetMcc, robots: dict[str, Robot]) -> None:
        # At 90 s: at 30, 60 or 75 s the core itself stalls (a robot held beside the stopped
        # one, inside its keep-out: docs/fleet.md, Known limits), whatever the network.
        if t >= 90.0 and not robots["b"].stopped:
            robots["b"].stopped = True
            m.system_error("b", t, 0x03)  # compass lost, then the safety stop

    drive(m, robots, local.frame, events=events)
    assert m.ending is not None and m.ending.code == EXIT_DONE, m.ending
    rep = {r.name: r for r in m.robots()}
    assert rep["b"].down is not None and "0x03" in rep["b"].down
    assert m.supervisor is not None and m.supervisor.reassigned_rows > 0
    assert rep["a"].finished and rep["c"].finished
    # Every row driven, b's remaining ones by the others (a row cut round b counts once).
    assert m.rows_done() == len(plan.rows)
    assert f"{len(plan.rows)}/{len(plan.rows)} rows by 2 robots" in m.ending.message
    assert "b down" in m.ending.message


def test_a_silent_robot_is_down_and_every_robot_down_cannot_finish(field) -> None:  # type: ignore[no-untyped-def]
    local, plan = field
    m = FleetMcc(plan, ["a"], ROBUROC4, local.frame, run=FleetRunParams(status_timeout_s=2.0))
    lat, lon = local.frame.to_latlon(*plan.waypoints[0])
    m.pose("a", 0.0, lat, lon, 0.0)
    m.guidance("a", 0.0, int(Mode.MANUAL), FLAGS)
    assert m.tick(0.0)  # started: its first grant
    for k in range(1, 40):
        m.tick(0.1 * k)
    assert m.ending is not None and m.ending.code == EXIT_UNFINISHED
    assert "every robot is down" in m.ending.message and "no Guidance status" in m.ending.message


def test_a_robot_taken_out_of_auto_or_a_refusal_aborts_the_whole_fleet(field) -> None:  # type: ignore[no-untyped-def]
    local, _ = field
    for how in ("mode", "refused", "operator"):
        m, robots = _team(field, ["a", "b"])

        def events(t: float, m: FleetMcc, robots: dict[str, Robot], how: str = how) -> None:
            if t >= 20.0 and m.ending is None:
                if how == "mode":
                    robots["a"].mode = int(Mode.MANUAL)  # the dashboard's Abort, say
                elif how == "refused":
                    m.refused("a", t, "AddWaypoint refused: 0x03 out of range")
                else:
                    m.operator_abort(t)

        sent = drive(m, robots, local.frame, events=events)
        assert m.ending is not None and m.ending.code == EXIT_ABORTED, (how, m.ending)
        # Every robot that is up is sent Abort, once, and nothing after it.
        m.tick(m.ending.t_s + 0.1)
        aborts = [s for s in sent if s.op == OP_ABORT]
        assert sorted(s.robot for s in aborts) == ["a", "b"], how
        assert sent[-len(aborts) :] == aborts


def test_no_position_in_time_cannot_start_and_params_are_checked(field) -> None:  # type: ignore[no-untyped-def]
    local, plan = field
    m = FleetMcc(plan, ["a", "b"], ROBUROC4, local.frame, run=FleetRunParams(pose_timeout_s=5.0))
    lat, lon = local.frame.to_latlon(*plan.waypoints[0])
    t = 0.0
    while m.ending is None and t < 10.0:
        m.pose("a", t, lat, lon, 0.0)
        m.guidance("a", t, int(Mode.MANUAL), FLAGS)
        m.guidance("b", t, int(Mode.MANUAL), FLAGS)
        assert m.tick(t) == []
        t += 0.1
    assert m.ending is not None and m.ending.code == EXIT_UNFINISHED
    assert "b reported no position" in m.ending.message
    with pytest.raises(ValueError, match="stall_s"):
        FleetRunParams(stall_s=0.0)
    with pytest.raises(ValueError, match="differ"):
        FleetMcc(plan, ["a", "a"], ROBUROC4, local.frame)
