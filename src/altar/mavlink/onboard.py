"""The MAVLink vehicle's view of the onboard runtime: the MCC robot interface plus the route
cursor, the antenna's fix and the parameters, all read from (and written to) the running nodes."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import replace
from typing import TYPE_CHECKING

from altar.mavlink.params import Param, ParamTable
from altar.protocol import DiagnosticsStatus, Mode, SensorId, SystemErrorCode
from altar.runtime.topics import GpsPosition, SystemError
from altar.server import Outcome, Sample

if TYPE_CHECKING:
    from altar.runtime.runtime import Runtime

#: Bounds of the writable parameters (the chain and the session validate too).
MAX_LINK_TIMEOUT_S = 600.0
#: System errors of protocol v1.1 not (yet) in SystemErrorCode.
_EXTRA_ERROR_NAMES = {0x0C: "RTK_CORRECTIONS_LOST"}


def error_name(code: int) -> str:
    """The system error's name, as STATUSTEXT carries it."""
    try:
        return SystemErrorCode(code).name
    except ValueError:
        return _EXTRA_ERROR_NAMES.get(code, "SYSTEM_ERROR")


class OnboardMavRobot:
    """Implements `altar.mavlink.vehicle.MavRobot` over a `Runtime`."""

    def __init__(self, runtime: Runtime) -> None:
        self.runtime = runtime
        self.robot = runtime.robot

    # --- the MCC robot interface, delegated ------------------------------------------------
    def mode(self) -> Mode:
        return self.robot.mode()

    def set_mode(self, mode: Mode) -> Outcome:
        return self.robot.set_mode(mode)

    def abort(self) -> None:
        self.robot.abort()

    def drive(self, linear_mps: float, angular_radps: float) -> Outcome:
        return self.robot.drive(linear_mps, angular_radps)

    def add_waypoint(self, lat_deg: float, lon_deg: float) -> Outcome:
        return self.robot.add_waypoint(lat_deg, lon_deg)

    def clear_waypoints(self) -> None:
        self.robot.clear_waypoints()

    def waypoints(self) -> Sequence[tuple[float, float]]:
        return self.robot.waypoints()

    def latest(self, sensor: SensorId) -> Sample | None:
        return self.robot.latest(sensor)

    def diagnostics(self) -> DiagnosticsStatus:
        return self.robot.diagnostics()

    def heard_from_mcc(self) -> None:
        self.robot.heard_from_mcc()

    def set_error_listener(self, listener: Callable[[SystemErrorCode], None] | None) -> None:
        raise NotImplementedError("the MAVLink endpoint subscribes to the SystemError topic")

    # --- beyond it -------------------------------------------------------------------------
    def gps_fix(self) -> GpsPosition | None:
        return self.runtime.topics.gps_position.latest

    def cursor(self) -> int:
        return self.runtime.planner.route.cursor

    def select_segment(self, index: int) -> None:
        self.runtime.planner.route.select(index)
        self.runtime.planner.publish_active()

    def on_system_error(self, callback: Callable[[int], None]) -> Callable[[], None]:
        """Every system error and alert the robot publishes (the same the MCC clients get)."""

        def forward(msg: SystemError) -> None:
            callback(int(msg.code))

        return self.runtime.topics.system_error.subscribe(forward)


def onboard_params(runtime: Runtime) -> ParamTable:
    """SPEED_SCALE, LINK_TIMEOUT, the failsafe limits (read-only), and the default law's
    tunables when it is the law in use. docs/mavlink.md lists them."""
    chain = runtime.controller.chain
    session = runtime.session
    fs = chain.params.failsafe

    def set_speed_scale(v: float) -> None:
        chain.speed_scale = v

    def set_link_timeout(v: float) -> None:
        session.link_timeout_s = v

    params = [
        Param(
            "SPEED_SCALE",
            "fraction of the planned speed profile (0, 1]",
            lambda: chain.speed_scale,
            set_speed_scale,
            0.01,
            1.0,
        ),
        Param(
            "LINK_TIMEOUT",
            "wall seconds without a packet (ALTAR) or heartbeat (MAVLink) before link loss",
            lambda: session.link_timeout_s,
            set_link_timeout,
            0.5,
            MAX_LINK_TIMEOUT_S,
        ),
        Param(
            "FS_XTE_ABORT",
            "cross-track error that stops auto (m; 0 = off) — read-only",
            lambda: fs.max_xte_abort_m or 0.0,
        ),
        Param(
            "FS_RTK_REQUIRE",
            "auto needs RTK fixed and its loss trips (1/0) — read-only",
            lambda: 1.0 if fs.require_rtk_fixed else 0.0,
        ),
        Param(
            "FENCE_VERTICES",
            "geofence polygon vertices in robot.toml (0 = none) — read-only",
            lambda: float(len(fs.geofence_local)),
        ),
    ]
    law = chain.controller
    from altar.guidance.default import PrecisionParams

    law_params = getattr(law, "params", None)
    decel_max = runtime.config.vehicle.wheel_decel_mps2  # what the base can brake
    if isinstance(law_params, PrecisionParams):
        for pid, field_name, meaning, lo, hi in (
            ("LOS_MIN_M", "lookahead_min_m", "line-of-sight distance floor (m)", 0.1, 5.0),
            ("LOS_TIME_S", "lookahead_time_s", "line-of-sight distance per speed (s)", 0.0, 3.0),
            ("HDG_GAIN", "heading_gain_per_m", "heading gain per metre (1/m)", 0.1, 20.0),
            ("INT_GAIN", "integral_gain_per_m", "cross-track integral gain (1/m)", 0.0, 5.0),
            ("DECEL_MPS2", "decel_mps2", "planning deceleration (m/s²)", 0.1, decel_max),
            ("STOP_GAIN", "stop_gain_per_s", "final approach gain (1/s)", 0.5, 10.0),
        ):
            params.append(_law_param(law, pid, field_name, meaning, lo, hi))
    return ParamTable(params)


def _law_param(law: object, pid: str, field_name: str, meaning: str, lo: float, hi: float) -> Param:
    def get() -> float:
        return float(getattr(law.params, field_name))  # type: ignore[attr-defined]

    def put(v: float) -> None:
        law.params = replace(law.params, **{field_name: v})  # type: ignore[attr-defined]

    return Param(pid, meaning, get, put, lo, hi)
