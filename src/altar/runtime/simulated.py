"""The simulated robot: the real runtime and drivers, with byte-level device emulators.

One world model (`altar.sim.world.World`) sits behind three emulators — the MB100 and the OS5000
on pseudo-terminals, the robuBOX on loopback UDP — and the runtime reads them through the same
drivers a real robot uses. The runtime's clock drives the world: each control tick advances it.

Truth and configuration are apart (simulation contract, version 2): the world and the emulators
use the scenario's truth (antenna, wheel factor, latency, jitter), while the robot is configured
from its `[robot]` table (`Scenario.configured_antenna_m`, `configured_wheel_factor`,
`robot.estimator`). The GPS emulator writes true UTC; the robot's clock is offset from GPS time by
`sensors.gps_clock_offset_s` (and steps by `gps_clock_steps`) through the receiver's epoch.
"""

from __future__ import annotations

import asyncio
import contextlib
import csv
import logging
import tempfile
from dataclasses import dataclass, replace
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

from altar.drivers.compass_os5000 import Os5000Config, Os5000Driver
from altar.drivers.gps_mb100 import Mb100Config, Mb100Driver
from altar.drivers.robubox import RobuboxConfig, RobuboxDriver
from altar.estimation.calibration import CompassCalibration
from altar.mavlink.config import MavlinkConfig
from altar.rtk.ntrip_config import NtripConfig
from altar.runtime.clock import ScaledClock, gps_epoch_for
from altar.runtime.controller_node import ControllerConfig
from altar.runtime.device_nodes import GpsNode, MagnetometerNode, RobuRoc4Node
from altar.runtime.planner_node import PlannerConfig
from altar.runtime.runtime import EstimatorFactory, Runtime, RuntimeConfig, default_estimator
from altar.sim.compass_emulator import CompassEmulator
from altar.sim.fault_injector import FaultInjector
from altar.sim.gps_emulator import GpsEmulator
from altar.sim.robubox_base import BaseConfig
from altar.sim.robubox_emulator import EmulatorConfig, RobuboxEmulator
from altar.sim.scenario import DEFAULT_ORIGIN, Scenario, parse_scenario
from altar.sim.trajectory import COLUMNS
from altar.sim.world import World
from altar.vehicle.params import ROBUROC4

if TYPE_CHECKING:
    from altar.recorder.robot import RecordOptions, RobotRecorder

log = logging.getLogger(__name__)

#: Seconds (wall) the MCC port may wait for the first GPS, compass and base samples.
READY_TIMEOUT_S = 10.0


def default_scenario() -> Scenario:
    """No --scenario: origin 57.0147 N 9.9860 E, at the origin facing east, ideal sensors."""
    return parse_scenario(
        {
            "name": "default-world",
            "origin": {"lat": DEFAULT_ORIGIN[0], "lon": DEFAULT_ORIGIN[1]},
            "waypoints": [[0.0, 0.0], [10.0, 0.0]],
            "start": {"x": 0.0, "y": 0.0, "heading_deg": 0.0},
        },
        "<default world>",
    )


#: The largest time scale a simulated robot accepts (robot seconds per wall second).
MAX_TIME_SCALE = 1000.0


@dataclass(frozen=True, slots=True)
class SimulatedRobotOptions:
    scenario: Scenario
    time_scale: float = 1.0
    listen_host: str = "127.0.0.1"
    listen_port: int = 7310
    log_path: Path | None = None
    calibration_path: Path | None = None
    calibrated: bool = False
    preload_route: bool = False
    controller: str | None = None
    require_rtk_fixed: bool = True
    rtk_loss: str = "stop"
    max_xte_abort_m: float | None = 1.0
    tls_dir: Path | None = None
    allowed_clients: frozenset[str] | None = None
    insecure: bool = False
    link_timeout_s: float = 5.0
    link_loss: str = "hold"
    battery_low_pct: int = 20
    battery_low_hold: bool = False
    #: The MAVLink endpoint (`--mavlink URL`); None: none.
    mavlink: MavlinkConfig | None = None
    #: The NTRIP client; None: none. Corrections lost after correction_timeout_s (0x0C).
    ntrip: NtripConfig | None = None
    correction_timeout_s: float = 10.0
    #: The flight recorder (altar.recorder): an MCAP file, and/or Foxglove's live view.
    record: RecordOptions | None = None
    #: The robot's state directory (`--state`): route, cursor, … kept across restarts.
    state_dir: Path | None = None
    #: The mission configuration (origin, geofence); None: the scenario's origin, no fence.
    planner: PlannerConfig | None = None

    def __post_init__(self) -> None:
        if not 0.0 < self.time_scale <= MAX_TIME_SCALE:
            raise ValueError(f"time scale {self.time_scale!r} is not in (0, {MAX_TIME_SCALE:g}]")


class SimulatedRobot:
    """Start with `await start()` (returns once the MCC port is open), stop with `await stop()`."""

    def __init__(
        self,
        options: SimulatedRobotOptions,
        estimator_factory: EstimatorFactory = default_estimator,
    ) -> None:
        self.options = options
        sc = options.scenario
        self._tmp = tempfile.TemporaryDirectory(prefix="altar-robot-")
        tmp = Path(self._tmp.name)
        self.clock = ScaledClock(options.time_scale, 0.05)
        self.world = World(sc, apply_mount=True)
        cal_path = options.calibration_path or tmp / "calibration.toml"
        calibration = None
        if options.calibrated:
            # Demo shortcut: the offset that undoes the world's mounting misalignment.
            calibration = CompassCalibration(
                heading_offset_deg=sc.sensors.mag_mount_deg, source="--calibrated (world truth)"
            )
        failsafe = replace(
            RuntimeConfig().failsafe,
            require_rtk_fixed=options.require_rtk_fixed,
            rtk_loss=options.rtk_loss,
            max_xte_abort_m=options.max_xte_abort_m,
        )
        # The robot's configuration (its robot.toml): the scenario's [robot] table, not the truth.
        self.config = RuntimeConfig(
            planner=options.planner or PlannerConfig(origin=sc.origin),
            controller=options.controller or sc.controller,
            estimator=sc.robot.estimator,
            speed_scale=sc.speed_scale,
            failsafe=failsafe,
            vehicle=replace(ROBUROC4, wheel_factor=sc.configured_wheel_factor),
            antenna_m=sc.configured_antenna_m,
            calibration_path=cal_path,
            listen_host=options.listen_host,
            listen_port=options.listen_port,
            tls_dir=options.tls_dir,
            allowed_clients=options.allowed_clients,
            insecure=options.insecure,
            link_timeout_s=options.link_timeout_s,
            link_loss=options.link_loss,
            control=ControllerConfig(
                battery_low_pct=options.battery_low_pct,
                battery_low_hold=options.battery_low_hold,
            ),
            mavlink=options.mavlink,
            ntrip=options.ntrip,
            correction_timeout_s=options.correction_timeout_s,
            state_dir=options.state_dir,
        )
        self.runtime = Runtime(
            self.config,
            self.clock,
            estimator_factory=estimator_factory,
            calibration=calibration,
        )
        self.recorder: RobotRecorder | None = None
        if options.record is not None:
            from altar.recorder.robot import open_robot_recorder

            self.recorder = open_robot_recorder(
                self.runtime, options.record, source="simulated-robot", scenario=sc
            )
        self.gps_emulator = GpsEmulator(
            self.world,
            tmp / "gps",
            utc_at_t0_s=self._gps_epoch,
            rtcm_timeout_s=sc.sensors.rtcm_timeout_s,
            true_time_s=lambda: self.world.t,
        )
        self.compass_emulator = CompassEmulator(self.world, tmp / "compass")
        self.base_emulator = RobuboxEmulator(
            EmulatorConfig(port=0, base=BaseConfig(wheel_factor=sc.vehicle.wheel_factor)),
            model=self.world,
            clock=lambda: self.world.t,
            advance_model=False,
        )
        #: The scenario's [faults], injected through the emulators on the robot's clock.
        self.faults = FaultInjector(
            sc.faults,
            self.gps_emulator,
            self.compass_emulator,
            self.base_emulator,
            seed=sc.seed,
            time_scale=options.time_scale,
        )
        now = self.clock.now
        self.gps_driver = Mb100Driver(Mb100Config(path=str(tmp / "gps")), now)
        self.runtime.rtcm.write = self.gps_driver.send  # RTCM corrections to the receiver
        self.compass_driver = Os5000Driver(Os5000Config(path=str(tmp / "compass")), now)
        self.base_driver: RobuboxDriver | None = None
        topics = self.runtime.topics
        if self.recorder is not None:
            self.recorder.tap_gps(self.gps_driver)
            self.recorder.tap_compass(self.compass_driver)
        self.gps_node = GpsNode(topics, self.gps_driver)
        self.magnetometer_node = MagnetometerNode(
            topics, self.compass_driver, lambda: self.runtime.controller.calibration
        )
        self.base_node: RobuRoc4Node | None = None
        self._log_file: IO[str] | None = None
        self._log: Any = None  # a csv writer while logging
        self._task: asyncio.Task[None] | None = None
        self.runtime.before_control = self._advance_world

    def _gps_epoch(self) -> float:
        """The receiver's UTC epoch now: the robot's clock (the world's true time here) minus
        GPS time is the scenario's offset plus the clock steps taken so far."""
        t = self.world.t
        return gps_epoch_for(self.world.robot_time(t) - t)

    @property
    def port(self) -> int:
        server = self.runtime.server
        if server is None:
            raise RuntimeError("the simulated robot is not started")
        return int(server.port)

    def _advance_world(self, t: float) -> None:
        world = self.world
        out = self.runtime.controller.last_output
        segment = out.segment_index if out is not None else -1
        mode = self.runtime.controller.mode
        while world.t + 0.005 <= t:
            world.step()
            self.faults.update(world.t)
            if self.recorder is not None:
                st = world.state
                v, w = world.true_speeds()
                self.recorder.truth(
                    world.t,
                    st.x_m,
                    st.y_m,
                    st.heading_rad,
                    v=v,
                    omega=w,
                    v_left=st.v_left_mps,
                    v_right=st.v_right_mps,
                    segment=segment,
                    mode=mode,
                )
            if self._log is not None:
                st = world.state
                v, w = world.true_speeds()
                self._log.writerow(
                    (
                        world.t,
                        st.x_m,
                        st.y_m,
                        st.heading_rad,
                        v,
                        w,
                        st.v_left_mps,
                        st.v_right_mps,
                        segment,
                        mode,
                    )
                )

    async def start(self) -> None:
        o = self.options
        self.runtime.check_listen_policy()  # before any device is touched
        if o.log_path is not None:
            self._log_file = open(o.log_path, "w", newline="", encoding="ascii")  # noqa: SIM115
            self._log = csv.writer(self._log_file, lineterminator="\n")
            self._log.writerow(COLUMNS)
        await self.gps_emulator.start()
        await self.compass_emulator.start()
        await self.base_emulator.start()
        host, port = self.base_emulator.address
        self.base_driver = RobuboxDriver(
            RobuboxConfig(
                host=host,
                port=port,
                local_host="127.0.0.1",
                wheel_factor=self.config.vehicle.wheel_factor,  # configured; the base has truth
            ),
            clock=self.clock.now,
        )
        self.base_node = RobuRoc4Node(self.runtime.topics, self.base_driver)
        if self.recorder is not None:
            self.recorder.tap_base(self.base_driver)
        # The clock and the world must run while drivers configure and the base handshakes.
        self._task = asyncio.create_task(self.runtime.run(), name="runtime")
        await self.gps_driver.start()
        await self.compass_driver.start()
        await self.base_driver.start()
        if o.preload_route and self.runtime.restored and len(self.runtime.planner.route):
            log.warning("--preload-route: not loaded, the kept route applies")
        elif o.preload_route:
            frame = self.world.frame
            planner = self.runtime.planner
            for x, y in o.scenario.waypoints:
                planner.add_waypoint(*frame.to_latlon(x, y))
            if o.scenario.start_segment:  # a resume mid-route: auto starts on that segment
                planner.route.select(o.scenario.start_segment)
                planner.publish_active()
        await self._wait_ready()
        await self.runtime.start_server()
        if self.recorder is not None:
            self.recorder.tap_server()
        log.info("simulated robot ready: MCC port %s:%d", o.listen_host, self.port)

    async def _wait_ready(self) -> None:
        t = self.runtime.topics
        loop = asyncio.get_running_loop()
        deadline = loop.time() + READY_TIMEOUT_S
        while not (t.gps_position.count and t.heading.count and t.velocity.count):
            if loop.time() > deadline:
                missing = [
                    name
                    for name, topic in (
                        ("GPS", t.gps_position),
                        ("compass", t.heading),
                        ("vehicle base", t.velocity),
                    )
                    if not topic.count
                ]
                raise TimeoutError(
                    f"no samples from {', '.join(missing)} within {READY_TIMEOUT_S:.0f} s"
                )
            await asyncio.sleep(0.02)

    async def wait(self) -> None:
        if self._task is not None:
            await self._task

    async def stop(self) -> None:
        """Stop the vehicle, then the drivers, then every emulator."""
        c = self.runtime.controller
        log.log(
            logging.WARNING if c.overruns else logging.INFO,
            "controller: %d cycles, %d overruns",
            c.cycles,
            c.overruns,
        )
        self.runtime.controller.abort()
        self.runtime.request_stop()
        if self._task is not None:
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await self._task
            self._task = None
        if self.runtime.server is not None:
            await self.runtime.server.close()
        await self.runtime.close_mavlink()
        await self.faults.close()
        if self.base_driver is not None:
            await self.base_driver.stop()
        await self.gps_driver.stop()
        await self.compass_driver.stop()
        await self.base_emulator.stop()
        await self.gps_emulator.stop()
        await self.compass_emulator.stop()
        if self._log_file is not None:
            self._log_file.close()
            self._log_file = None
            self._log = None
        if self.recorder is not None:
            self.recorder.close()
        self._tmp.cleanup()
