"""The in-memory robot: route semantics, modes, dead-man, calibration, motion (manual clocks)."""

from __future__ import annotations

import math

from altar.fake_robot import FakeRobot, FakeRobotParams
from altar.geo import LocalFrame
from altar.protocol import (
    GuidanceStatus,
    Mode,
    PoseStatus,
    ResponseCode,
    SensorId,
    SystemErrorCode,
)

LAT0, LON0 = 57.0147, 9.9860
F = LocalFrame.at(LAT0, LON0)


class Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def robot(**kw: object) -> tuple[FakeRobot, Clock]:
    c = Clock()
    return FakeRobot(FakeRobotParams(**kw), clock=c, wall=c), c  # type: ignore[arg-type]


def test_merge_under_0_1_m_and_mission_origin_rule() -> None:
    r, _ = robot()
    far = F.to_latlon(1999.0, 0.0)
    assert r.add_waypoint(*far).accepted  # the first waypoint is the origin
    assert r.add_waypoint(*F.to_latlon(1999.0, 0.09)).accepted  # merged
    assert r.waypoints() == (far,)
    # 2 km from the origin (the first waypoint), not from the vehicle.
    assert r.add_waypoint(LAT0, LON0).accepted
    assert r.add_waypoint(*F.to_latlon(-10.0, 0.0)).code == ResponseCode.OUT_OF_RANGE
    assert len(r.waypoints()) == 2
    r.clear_waypoints()  # after a clear the next waypoint is the origin again
    assert r.add_waypoint(*F.to_latlon(-10.0, 0.0)).accepted


def test_configured_origin_geofence_and_capacity() -> None:
    fence = tuple(F.to_latlon(x, y) for x, y in ((-50, -50), (50, -50), (50, 50), (-50, 50)))
    r, _ = robot(origin=(LAT0, LON0), max_distance_m=100.0, geofence=fence, capacity=2)
    assert r.add_waypoint(*F.to_latlon(101.0, 0.0)).code == ResponseCode.OUT_OF_RANGE
    assert r.add_waypoint(*F.to_latlon(0.0, 60.0)).code == ResponseCode.OUT_OF_RANGE  # fence
    assert r.add_waypoint(*F.to_latlon(0.0, 40.0)).accepted
    assert r.add_waypoint(*F.to_latlon(10.0, 40.0)).accepted
    assert r.add_waypoint(*F.to_latlon(10.0, 40.05)).accepted  # merged: no room needed
    assert r.add_waypoint(*F.to_latlon(20.0, 40.0)).code == ResponseCode.LIST_FULL


def test_drive_moves_the_pose_and_the_dead_man_stops_it() -> None:
    r, c = robot()
    assert r.drive(1.0, 0.0).accepted
    c.t = 0.4
    assert abs(r.state.x_m) < 1e-9 and r.state.y_m > 0.05  # heading north (compass 0°)
    c.t = 3.0
    y_stop = r.state.y_m
    assert r.state.v_left_mps == r.state.v_right_mps == 0.0
    c.t = 4.0
    assert r.state.y_m == y_stop < 1.0  # stopped within 0.5 s + braking
    pose = r.latest(SensorId.POSE)
    assert pose is not None and isinstance(pose.status, PoseStatus)
    assert pose.status.lat_deg > LAT0 and pose.t_s == 4.0


def test_wheels_never_turn_opposite() -> None:
    r, c = robot()
    r.drive(0.2, 3.0)
    for i in range(1, 40):
        c.t = i * 0.01
        s = r.state
        assert s.v_left_mps * s.v_right_mps >= -1e-12


def test_auto_route_end_stays_in_auto_and_extension_resumes() -> None:
    r, c = robot()
    for x, y in ((0.0, 0.0), (0.0, 10.0)):
        r.add_waypoint(*F.to_latlon(x, y))
    assert r.set_mode(Mode.AUTO).accepted
    c.t = 30.0
    g = r.latest(SensorId.GUIDANCE)
    assert g is not None and isinstance(g.status, GuidanceStatus)
    assert r.mode() == Mode.AUTO and g.status.segment_index == 0xFFFF
    assert not g.status.flags & 0x04  # route no longer active
    assert math.hypot(r.state.x_m, r.state.y_m - 10.0) < 0.15
    assert r.latest(SensorId.AIM) is None
    r.add_waypoint(*F.to_latlon(0.0, 20.0))
    c.t = 31.0
    g = r.latest(SensorId.GUIDANCE)
    assert g is not None and isinstance(g.status, GuidanceStatus)
    assert g.status.segment_index == 1 and g.status.flags & 0x04
    assert r.latest(SensorId.AIM) is not None
    # Set differential in auto switches to manual; abort keeps list and cursor.
    assert r.drive(0.0, 0.0).accepted and r.mode() == Mode.MANUAL
    r.abort()
    assert len(r.waypoints()) == 3 and r.cursor == 1
    r.set_mode(Mode.AUTO)
    r.clear_waypoints()
    assert r.mode() == Mode.MANUAL and r.waypoints() == () and r.cursor == 0


def test_calibration_run_in_mode_3() -> None:
    r, c = robot(calibrated=False)
    assert r.set_mode(Mode.AUTO).code == ResponseCode.REFUSED
    assert r.set_mode(Mode.CALIBRATE).accepted
    for i in range(1, 80):  # drive straight above 2 m/s, feeding the dead-man
        c.t = i * 0.1
        r.drive(2.5, 0.0)
        assert r.mode() in (Mode.CALIBRATE, Mode.MANUAL)
    assert r.calibrated and r.mode() == Mode.MANUAL
    assert r.set_mode(Mode.AUTO).accepted


def test_safety_stop_refuses_motion_until_set_mode() -> None:
    r, _ = robot()
    sent: list[int] = []
    r.set_error_listener(sent.append)
    r.trigger_safety_stop(SystemErrorCode.HEADING_LOST)
    assert sent == [0x05, 0x08]
    assert r.drive(0.5, 0.0).code == ResponseCode.REFUSED
    assert r.set_mode(Mode.MANUAL).accepted
    assert r.drive(0.5, 0.0).accepted
