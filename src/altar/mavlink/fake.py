"""The MAVLink vehicle over the in-memory robot (`altar.fake_robot.FakeRobot`): for the
bandwidth bench, the fuzzer and unit tests, without the runtime."""

from __future__ import annotations

from collections.abc import Callable, Sequence

from altar.fake_robot import FakeRobot
from altar.protocol import DiagnosticsStatus, Mode, PoseStatus, SensorId, SystemErrorCode
from altar.runtime.topics import GpsPosition
from altar.server import Outcome, Sample


class FakeMavRobot:
    """Implements `altar.mavlink.vehicle.MavRobot` by delegating to a FakeRobot."""

    def __init__(self, robot: FakeRobot) -> None:
        self.fake = robot

    def mode(self) -> Mode:
        return self.fake.mode()

    def set_mode(self, mode: Mode) -> Outcome:
        return self.fake.set_mode(mode)

    def abort(self) -> None:
        self.fake.abort()

    def drive(self, linear_mps: float, angular_radps: float) -> Outcome:
        return self.fake.drive(linear_mps, angular_radps)

    def add_waypoint(self, lat_deg: float, lon_deg: float) -> Outcome:
        return self.fake.add_waypoint(lat_deg, lon_deg)

    def clear_waypoints(self) -> None:
        self.fake.clear_waypoints()

    def waypoints(self) -> Sequence[tuple[float, float]]:
        return self.fake.waypoints()

    def latest(self, sensor: SensorId) -> Sample | None:
        return self.fake.latest(sensor)

    def diagnostics(self) -> DiagnosticsStatus:
        return self.fake.diagnostics()

    def heard_from_mcc(self) -> None:
        self.fake.heard_from_mcc()

    def set_error_listener(self, listener: Callable[[SystemErrorCode], None] | None) -> None:
        self.fake.set_error_listener(listener)

    def gps_fix(self) -> GpsPosition | None:
        s = self.fake.latest(SensorId.POSE)
        if s is None or not isinstance(s.status, PoseStatus):
            return None
        p = s.status
        return GpsPosition(
            s.t_s, s.t_s, p.lat_deg, p.lon_deg, p.speed_mps, p.heading_deg, p.position_mode,
            p.satellites,
        )  # fmt: skip

    def cursor(self) -> int:
        return self.fake.cursor

    def select_segment(self, index: int) -> None:
        n = len(self.fake.waypoints())
        self.fake._cursor = max(0, min(index, max(n - 1, 0)))  # the fake has no select of its own
