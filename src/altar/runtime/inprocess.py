"""The runtime on an in-process world: measurements as messages, no pseudo-terminals or UDP.

Same runtime, same server, same chain as `altar robot`; only the device nodes are replaced by a
bridge that publishes the world's measurements on the topics and applies ROC4SetVelocity to the
world. It runs at high time scales (tests, demos) where the byte-level path would be starved.
"""

from __future__ import annotations

import asyncio
import contextlib
from dataclasses import replace

from altar.estimation.calibration import CompassCalibration
from altar.estimation.clock import DAY_S
from altar.geo import compass_deg_to_heading_rad
from altar.runtime.clock import ScaledClock, gps_epoch_for
from altar.runtime.planner_node import PlannerConfig
from altar.runtime.runtime import EstimatorFactory, Runtime, RuntimeConfig, default_estimator
from altar.runtime.topics import GpsPosition, Heading, Roc4Battery, Roc4Velocity
from altar.sim.scenario import Scenario
from altar.sim.world import World


class WorldBridge:
    """Publishes the world's GPS, compass and odometry; drives the world from the commands."""

    def __init__(self, runtime: Runtime, world: World, wheel_factor: float) -> None:
        self.runtime = runtime
        self.world = world
        self.wheel_factor = wheel_factor
        self.feedback = True  # tests switch the base's feedback off
        self.battery_pct = 100
        runtime.topics.set_velocity.subscribe(
            lambda cmd: world.set_robot_command(cmd.v_mps, cmd.omega_radps, wheel_factor)
        )

    def advance(self, t: float) -> None:
        w = self.world
        w.advance(t)
        topics = self.runtime.topics
        for fix in w.pop_gps():
            lat, lon = fix.latlon
            # The robot's clock reads the world's true time here; its offset from GPS time (and
            # its steps) goes into the fix's time of day, as the byte-level GPS emulator does.
            epoch = gps_epoch_for(w.robot_time(fix.t_arrival_s) - fix.t_arrival_s)
            topics.gps_position.publish(
                GpsPosition(
                    fix.t_arrival_s,
                    (epoch + fix.t_fix_s) % DAY_S,
                    lat,
                    lon,
                    fix.speed_mps,
                    fix.course_deg,
                    fix.position_mode,
                    fix.satellites,
                ),
                fix.t_arrival_s,
            )
        for r in w.pop_compass():
            # What the magnetometer node would compute from Mx, My: the compass heading.
            topics.heading.publish(
                Heading(r.t_s, r.heading_deg, compass_deg_to_heading_rad(r.heading_deg), 0.0, 0.0),
                r.t_s,
            )
        if self.feedback:
            odo = w.odometry()
            k = self.wheel_factor
            vl, vr = odo.v_left_base_mps * k, odo.v_right_base_mps * k
            c = w.params.half_track_m
            topics.velocity.publish(Roc4Velocity(t, (vl + vr) / 2, (vr - vl) / (2 * c)), t)
            topics.battery.publish(Roc4Battery(t, 2, self.battery_pct), t)


class InProcessRobot:
    """`await start()` → MCC port open on 127.0.0.1:`port`; `await stop()`."""

    def __init__(
        self,
        scenario: Scenario,
        *,
        time_scale: float = 20.0,
        calibrated: bool = True,
        controller: str | None = None,
        config: RuntimeConfig | None = None,
        estimator_factory: EstimatorFactory = default_estimator,
        listen_port: int = 0,
    ) -> None:
        self.scenario = scenario
        self.clock = ScaledClock(time_scale, 0.05)
        self.world = World(scenario, apply_mount=True)
        base = config if config is not None else RuntimeConfig()
        self.config = replace(
            base,
            planner=replace(base.planner, origin=scenario.origin)
            if base.planner.origin is None
            else base.planner,
            controller=controller or scenario.controller,
            estimator=base.estimator or scenario.robot.estimator,
            speed_scale=scenario.speed_scale,
            # The robot is configured from [robot]; the world keeps the truth.
            vehicle=replace(base.vehicle, wheel_factor=scenario.configured_wheel_factor),
            antenna_m=scenario.configured_antenna_m,
            listen_port=listen_port,
        )
        calibration = (
            CompassCalibration(heading_offset_deg=scenario.sensors.mag_mount_deg)
            if calibrated
            else None
        )
        self.runtime = Runtime(
            self.config, self.clock, estimator_factory=estimator_factory, calibration=calibration
        )
        self.bridge = WorldBridge(self.runtime, self.world, self.config.vehicle.wheel_factor)
        self.runtime.before_control = self.bridge.advance
        self._task: asyncio.Task[None] | None = None

    @property
    def port(self) -> int:
        assert self.runtime.server is not None
        return int(self.runtime.server.port)

    async def start(self) -> None:
        self._task = asyncio.create_task(self.runtime.run(), name="runtime")
        t = self.runtime.topics
        for _ in range(1000):
            if t.gps_position.count and t.heading.count and t.velocity.count:
                break
            await asyncio.sleep(0.005)
        await self.runtime.start_server()

    async def stop(self) -> None:
        self.runtime.request_stop()
        if self._task is not None:
            with contextlib.suppress(asyncio.CancelledError):
                await self._task
        if self.runtime.server is not None:
            await self.runtime.server.close()

    async def __aenter__(self) -> InProcessRobot:
        await self.start()
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.stop()


__all__ = ["InProcessRobot", "PlannerConfig", "WorldBridge"]
