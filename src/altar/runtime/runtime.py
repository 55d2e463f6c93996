"""The onboard runtime: bus, the planner and controller nodes, the server, one clock, one tick.

Device nodes (GPS, magnetometer, vehicle base) are attached by the launcher, which knows whether
the devices are real or emulated. The tick loop advances the clock by at most one control period
per tick, lets the launcher advance a simulated world, lets the drivers deliver what arrived, then
runs the controller.
"""

from __future__ import annotations

import asyncio
import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from altar.control.chain import MODE_AUTO, ChainParams, OnboardChain
from altar.control.failsafe import FailsafeParams, StopReason
from altar.estimation.calibration import (
    CalibrationError,
    CompassCalibration,
    dump_calibration,
    parse_calibration,
)
from altar.estimation.estimator import Estimator
from altar.estimation.passthrough import PassthroughEstimator
from altar.guidance.registry import make_controller
from altar.mavlink.config import MavlinkConfig
from altar.mission.session import MissionSession
from altar.mission.state import Geofence, RobotState
from altar.rtk.forwarder import RtcmForwarder
from altar.rtk.ntrip_config import NtripConfig
from altar.runtime.clock import Clock
from altar.runtime.controller_node import ControllerConfig, ControllerNode
from altar.runtime.planner_node import PlannerConfig, WaypointPlannerNode
from altar.runtime.robot import OnboardRobot
from altar.runtime.state_store import Loaded, StateStore, atomic_write, load_with_fallback
from altar.runtime.topics import Topics
from altar.server import MccServer
from altar.vehicle.params import ROBUROC4, VehicleParams

log = logging.getLogger(__name__)

#: How the estimator is chosen for a controller (the precision work may register better ones).
EstimatorFactory = Callable[[str, "RuntimeConfig"], Estimator]


def passthrough_estimator(controller: str, config: RuntimeConfig) -> Estimator:
    return PassthroughEstimator(config.vehicle.half_track_m)


def default_estimator(controller: str, config: RuntimeConfig) -> Estimator:
    """The configured estimator (`estimator = "fusion" | "passthrough"`), else the one `altar sim`
    gives the same controller (estimation/select.py), built from the configured vehicle and
    antenna position: the same chain on the robot as in the simulator."""
    from altar.estimation.select import estimator_for_controller, make_estimator

    name = config.estimator or estimator_for_controller(controller)
    return make_estimator(name, config.vehicle, config.antenna_m)


@dataclass(frozen=True, slots=True)
class RuntimeConfig:
    """What a robot's configuration holds (and nothing a scenario's disturbances say)."""

    planner: PlannerConfig = field(default_factory=PlannerConfig)
    controller: str = "default"
    #: "fusion" or "passthrough"; None = the controller's own (estimation/select.py).
    estimator: str | None = None
    speed_scale: float = 1.0
    #: The robot guards the cross-track error too (`altar sim` does not: it measures laws).
    failsafe: FailsafeParams = field(default_factory=lambda: FailsafeParams(max_xte_abort_m=1.0))
    control: ControllerConfig = field(default_factory=ControllerConfig)
    vehicle: VehicleParams = ROBUROC4
    #: Antenna position in the vehicle frame (x forward, y left) from the centre (m).
    antenna_m: tuple[float, float] = (0.0, 0.0)
    calibration_path: Path | None = None
    listen_host: str = "127.0.0.1"
    listen_port: int = 7310
    #: Mutual TLS on the MCC link (docs/security.md): the key folder of `altar keys init`, and
    #: optionally the client names allowed in. None: plain TCP (loopback only, unless insecure).
    tls_dir: Path | None = None
    allowed_clients: frozenset[str] | None = None
    insecure: bool = False
    #: The controlling MCC counts as lost after this many WALL seconds without a packet from it;
    #: "hold" stops the robot, "continue" finishes the route and then stops.
    link_timeout_s: float = 5.0
    link_loss: str = "hold"
    #: The MAVLink 2 endpoint (docs/mavlink.md); None or no URLs: none.
    mavlink: MavlinkConfig | None = None
    #: RTK corrections (docs/rtk.md): the NTRIP client's settings (None: none), and how long
    #: without a forwarded RTCM frame means corrections lost (0x0C).
    ntrip: NtripConfig | None = None
    correction_timeout_s: float = 10.0
    #: The robot's state directory (docs/runtime.md, "Persistent state"): the route, cursor,
    #: origin, geofence and parameters are kept in it; None: nothing is kept.
    state_dir: Path | None = None
    #: Where the geofence (planner.geofence) came from, as kept with it (a file, robot.toml).
    geofence_source: str = ""

    def __post_init__(self) -> None:
        from altar.estimation.select import ESTIMATORS

        if self.estimator is not None and self.estimator not in ESTIMATORS:
            raise ValueError(f"estimator {self.estimator!r} is not one of {', '.join(ESTIMATORS)}")
        if self.link_loss not in ("hold", "continue"):
            raise ValueError(f"link_loss {self.link_loss!r} is not 'hold' or 'continue'")
        if not self.link_timeout_s > 0:
            raise ValueError(f"link_timeout_s {self.link_timeout_s!r} must be > 0 s")


def load_calibration_file(path: Path | None) -> CompassCalibration | None:
    """The calibration file, or None when there is none yet (the robot is uncalibrated)."""
    return load_calibration(path).value


def load_calibration(path: Path | None) -> Loaded[CompassCalibration]:
    """The calibration file, else its previous good copy (saying why); CalibrationError when
    neither is usable; no value when there is none yet (the robot is uncalibrated)."""
    if path is None:
        return Loaded(None)
    try:
        return load_with_fallback(path, parse_calibration)
    except ValueError as e:
        raise CalibrationError(str(e)) from None


def kept_geofence(config: RuntimeConfig, kept: RobotState | None) -> RuntimeConfig:
    """The geofence in force: the configured one, else the kept one (with its origin)."""
    if kept is None or kept.geofence is None or config.planner.geofence:
        return config
    origin = config.planner.origin or kept.origin
    if origin is None:
        return config
    planner = replace(config.planner, origin=origin, geofence=kept.geofence.vertices)
    log.warning("geofence: the kept one (%s) applies", kept.geofence.source or "no source")
    return replace(config, planner=planner, geofence_source=kept.geofence.source)


class Runtime:
    """The robot's brain, independent of where its measurements come from."""

    def __init__(
        self,
        config: RuntimeConfig,
        clock: Clock,
        *,
        wall: Callable[[], float] = time.monotonic,
        estimator_factory: EstimatorFactory = default_estimator,
        calibration: CompassCalibration | None = None,
    ) -> None:
        #: The kept state (None: no state directory, or nothing kept yet).
        self.state_store: StateStore | None = None
        #: True when this start came back from kept state (the restart notice is out).
        self.restored = False
        kept: Loaded[RobotState] = Loaded(None)
        if config.state_dir is not None:
            self.state_store = StateStore(config.state_dir)
            kept = self.state_store.load()  # StateFileError: `altar robot` exits 2
            config = kept_geofence(config, kept.value)
        self.config = config
        self.clock = clock
        self.wall = wall
        self.topics = Topics()
        self.planner = WaypointPlannerNode(self.topics, config.planner, clock.now)
        failsafe = config.failsafe
        if config.planner.geofence:
            if self.planner.frame is None:
                raise ValueError("a geofence needs a configured mission origin")
            to_local = self.planner.frame.to_local
            fence = tuple(to_local(*p) for p in config.planner.geofence)
            holes = tuple(tuple(to_local(*p) for p in h) for h in config.planner.geofence_holes)
            failsafe = replace(failsafe, geofence_local=fence, geofence_holes_local=holes)
        chain = OnboardChain(
            make_controller(config.controller),
            estimator_factory(config.controller, config),
            self.planner.route,
            ChainParams(
                failsafe=failsafe,
                speed_scale=config.speed_scale,
                control_period_s=config.control.control_period_s,
            ),
        )
        calibration_fell_back = None
        if calibration is None:
            loaded_cal = load_calibration(config.calibration_path)
            calibration, calibration_fell_back = loaded_cal.value, loaded_cal.fell_back
        self.controller = ControllerNode(
            self.topics,
            self.planner,
            chain,
            calibration,
            self._store_calibration,
            clock.now,
            wall,
            config.control,
            config.vehicle,
        )
        self.robot = OnboardRobot(self.topics, self.planner, self.controller)
        #: One control rule for every ground station (the MCC server and the MAVLink endpoint).
        self.session = MissionSession(config.link_timeout_s)
        self.server: MccServer | None = None
        self.mavlink: Any = None  # altar.mavlink.endpoint.MavlinkEndpoint once started
        #: RTCM from NTRIP and GPS_RTCM_DATA to the GPS port (the launcher sets `.write`).
        self.rtcm = RtcmForwarder(clock.now, config.correction_timeout_s)
        self.robot.corrections = self.rtcm  # Diagnostics: correction age, flags bit2
        self.ntrip: Any = None  # altar.rtk.ntrip.NtripClient once started
        self.before_control: Callable[[float], None] | None = None
        #: Told each control cycle, in wall seconds: how late it started against its schedule,
        #: and how long from its start until its command was out (the soak's figures).
        self.cycle_observer: Callable[[float, float], None] | None = None
        self.ticks = 0
        self._stop = asyncio.Event()
        #: Writable parameters as last set (kept), and the cursor last written.
        self._parameters: dict[str, float] = {}
        self._kept_cursor = self.planner.route.cursor
        if kept.value is not None or calibration_fell_back is not None:
            self._restore(kept, calibration_fell_back)
        self.planner.on_changed = self.save_state

    # --- the kept state ---------------------------------------------------------------------
    def _restore(self, kept: Loaded[RobotState], calibration_fell_back: str | None) -> None:
        """Come up from kept state: its route and cursor, its parameters, mode 2 standing, and
        the restart notice (0x09) until an MCC commands."""
        state = kept.value
        if state is not None:
            why = self.planner.restore(state.origin, state.route, state.cursor)
            if why is not None:
                log.error("the kept route does not fit the configuration (%s): not restored", why)
            self._kept_cursor = self.planner.route.cursor
            self._apply_parameters(state.parameters)
            log.warning(
                "restarted from %s: a route of %d waypoints, cursor on segment %d; standing in "
                "mode 2 until an MCC commands (system error 0x09)",
                kept.path,
                len(self.planner.route),
                self.planner.route.cursor,
            )
        else:
            log.warning("restarted: standing in mode 2 until an MCC commands (system error 0x09)")
        self.session.announce_restart()
        self.restored = True

    def _apply_parameters(self, params: tuple[tuple[str, float], ...]) -> None:
        if not params:
            return
        from altar.mavlink.onboard import onboard_params
        from altar.mavlink.params import ParamError

        table = onboard_params(self)
        for name, value in params:
            try:
                table.set(name, value)
                self._parameters[name] = value
            except ParamError as e:
                log.warning("kept parameter not applied: %s", e)

    def _parameter_set(self, name: str, value: float) -> None:
        self._parameters[name] = value
        self.save_state()

    def kept_state(self) -> RobotState:
        """The state as it stands (what `save_state` writes)."""
        p = self.planner
        fence = self.config.planner.geofence
        return RobotState(
            origin=p.origin,
            route=tuple(p.get_waypoints()),
            cursor=p.route.cursor,
            geofence=Geofence(fence, self.config.geofence_source) if fence else None,
            parameters=tuple(sorted(self._parameters.items())),
        )

    def save_state(self) -> None:
        """Write the kept state if it changed (durable on return; a write error is logged)."""
        store = self.state_store
        if store is None:
            return
        self._kept_cursor = self.planner.route.cursor
        try:
            store.save(self.kept_state())
        except OSError as e:
            log.error("robot state not saved in %s: %s", store.path, e)

    def _store_calibration(self, cal: CompassCalibration) -> None:
        path = self.config.calibration_path
        if path is None:
            return
        # Atomic, fsynced, the previous one kept: a crash never leaves half a calibration file.
        atomic_write(path, dump_calibration(cal))
        log.info("calibration stored in %s", path)

    def check_listen_policy(self) -> None:
        """Refuse (ValueError) a non-loopback MCC address without TLS unless insecure."""
        from altar.tls import require_tls_for

        c = self.config
        require_tls_for(c.listen_host, c.tls_dir, c.insecure)
        if c.mavlink is not None:
            from altar.mavlink.config import require_signing_for

            require_signing_for(c.mavlink, c.insecure)
            if c.mavlink.urls and c.mavlink.signing_key_file is not None:
                from altar.mavlink.signing import read_key

                read_key(c.mavlink.signing_key_file)  # a bad key fails before anything opens

    async def start_server(self) -> MccServer:
        c = self.config
        self.check_listen_policy()
        ssl_context = None
        if c.tls_dir is not None:
            from altar.tls import server_context

            ssl_context = server_context(c.tls_dir, c.allowed_clients)
        self.server = MccServer(
            self.robot,
            c.listen_host,
            c.listen_port,
            clock=self.clock.now,
            time_scale=self.clock.time_scale,
            ssl=ssl_context,
            session=self.session,
            wall=self.wall,
        )
        await self.server.start()
        await self.start_mavlink()
        await self.start_ntrip()
        return self.server

    async def start_mavlink(self) -> None:
        """The MAVLink endpoint on the same session as the MCC server (if configured)."""
        m = self.config.mavlink
        if m is None or not m.urls or self.mavlink is not None:
            return
        from altar.mavlink.endpoint import MavlinkEndpoint
        from altar.mavlink.onboard import OnboardMavRobot, error_name, onboard_params
        from altar.mavlink.protocol_version import ProtocolVersionMessage
        from altar.mavlink.vehicle import MavlinkVehicle

        robot = OnboardMavRobot(self)
        v = self.config.vehicle
        params = onboard_params(self)
        params.on_set = self._parameter_set  # kept across restarts
        vehicle = MavlinkVehicle(
            robot,
            self.session,
            params=params,
            sysid=m.sysid,
            max_linear_mps=v.max_wheel_speed_mps,
            max_angular_radps=v.measured_max_yaw_rate_radps,
            on_protocol_version=ProtocolVersionMessage,
            on_rtcm=lambda data: self.rtcm.feed("mavlink", data),
        )
        endpoint = MavlinkEndpoint(
            vehicle, m, clock=self.clock.now, time_scale=self.clock.time_scale, wall=self.wall
        )
        await endpoint.start()
        robot.on_system_error(lambda code: endpoint.send_system_error(code, error_name(code)))
        self.mavlink = endpoint
        log.info("MAVLink endpoint on %s", ", ".join(str(u) for u in m.urls))

    async def close_mavlink(self) -> None:
        """Stop the MAVLink endpoint and the NTRIP client (both end with the servers)."""
        if self.mavlink is not None:
            await self.mavlink.close()
            self.mavlink = None
        if self.ntrip is not None:
            await self.ntrip.stop()
            self.ntrip = None

    async def start_ntrip(self) -> None:
        """The NTRIP client, when [ntrip] is configured: its RTCM goes to the forwarder."""
        n = self.config.ntrip
        if n is None or self.ntrip is not None:
            return
        from altar.rtk.ntrip import NtripClient

        self.ntrip = NtripClient(n, lambda data: self.rtcm.feed("ntrip", data), self._gga)
        self.ntrip.start()

    def _gga(self) -> bytes | None:
        """The robot's position as a GGA sentence for the caster (VRS casters need one)."""
        from altar.rtk.gga import format_gga

        g = self.topics.gps_position.latest
        if g is None:
            return None
        return format_gga(g.lat_deg, g.lon_deg, g.position_mode, g.satellites, time.time())

    def _watch_link(self) -> None:
        """The link-loss failsafe: the controlling MCC silent (or gone) for link_timeout_s of
        wall time is lost; control is released to the next client and, in auto, the robot
        holds (or finishes the route). In manual the 0.5 s dead-man has already stopped it."""
        silent = self.session.check_link(self.wall())
        if silent is None:
            return
        log.warning("MCC link lost: no packet for %.1f s; control released", silent)
        if self.controller.mode == MODE_AUTO:
            self.controller.link_lost(finish_route=self.config.link_loss == "continue")

    def request_stop(self) -> None:
        self._stop.set()

    async def run(self) -> None:
        """The control tick until `request_stop()`; the vehicle is commanded to zero on exit."""
        period = self.config.control.control_period_s
        wall_period = period / self.clock.time_scale
        next_wall = time.monotonic()
        try:
            while not self._stop.is_set():
                started = time.monotonic()
                self.clock.tick()
                now = self.clock.now()
                if self.before_control is not None:
                    self.before_control(now)
                # Let the drivers read what the devices (or emulators) wrote meanwhile.
                await asyncio.sleep(0)
                await asyncio.sleep(0)
                self.controller.step()
                commanded = time.monotonic()
                if self.planner.route.cursor != self._kept_cursor:
                    self.save_state()  # a segment reached: the cursor survives a crash
                if self.session.restart_notice_due(self.wall()):
                    self.controller.raise_alert(StopReason.RUNTIME_RESTARTED)
                self._watch_link()
                if self.rtcm.check_lost():
                    log.warning("RTK corrections lost: none forwarded for %.0f s",
                                self.config.correction_timeout_s)  # fmt: skip
                    self.controller.raise_alert(StopReason.RTK_CORRECTIONS_LOST)
                self.ticks += 1
                if self.cycle_observer is not None:
                    self.cycle_observer(started - next_wall, commanded - started)
                next_wall += wall_period
                delay = next_wall - time.monotonic()
                if delay < 0:
                    self.controller.overruns += 1
                    next_wall = time.monotonic()
                    delay = 0
                # A plain sleep: wait_for on the stop event would make a task and a timer
                # every cycle; a stop is seen at the next cycle, one period later at most.
                await asyncio.sleep(delay)
        finally:
            self.controller.abort()
