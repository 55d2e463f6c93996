"""The simulated world as a process of its own: the World behind the byte-level emulators.

`WorldHost` is what `altar world` runs: one `World` advanced in wall time, the MB100 and the
OS5000 on pseudo-terminals (stable symlinks in a directory), the robuBOX on a UDP port, and the
scenario's `[faults]` injected on the world's clock. It writes a robot.toml for those devices, so
`altar robot --config` runs against them exactly as on hardware, in another process that may
die and start again while the world keeps running (the base's 1 s watchdog stops the vehicle of
a dead runtime, as a real robuBOX does).
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import os
import time
from pathlib import Path

from altar.sim.compass_emulator import CompassEmulator
from altar.sim.fault_injector import FaultInjector
from altar.sim.gps_emulator import GpsEmulator, Mb100Params
from altar.sim.robubox_base import BaseConfig
from altar.sim.robubox_emulator import EmulatorConfig, RobuboxEmulator
from altar.sim.scenario import Scenario
from altar.sim.world import World

log = logging.getLogger(__name__)

#: How often the world is advanced to the wall clock (s).
TICK_S = 0.01
#: A runtime killed long ago no longer gets statuses (see BaseConfig.forget_silent_after_s).
FORGET_SILENT_CLIENTS_S = 30.0
#: The MCC listen address written into the robot.toml by default (the robot's own default).
DEFAULT_LISTEN = "127.0.0.1:7310"


def utc_time_of_day_s() -> float:
    """Seconds since 00:00 UTC now: the emulated receiver's epoch at the world's start."""
    return time.time() % 86400.0


def _toml_str(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def robot_toml_text(
    scenario: Scenario,
    gps_path: Path,
    compass_path: Path,
    base_host: str,
    base_port: int,
    listen: str = DEFAULT_LISTEN,
    calibration_file: str | None = None,
    state_dir: str | None = None,
) -> str:
    """A robot.toml for the emulated devices, configured as the scenario's `[robot]` says
    (antenna, wheel factor, estimator: what the robot was told, not the truth). `state_dir`:
    the robot's own state directory, relative to the file (a fleet's files share a folder)."""
    lat, lon = scenario.origin
    ax, ay = scenario.configured_antenna_m
    lines = [
        "# Written by `altar world` for its emulated devices (docs/simulation.md).",
        "[mission]",
        f"origin = {{ lat = {lat!r}, lon = {lon!r} }}",
        "[controller]",
        f"name = {_toml_str(scenario.controller)}",
        f"speed_scale = {scenario.speed_scale!r}",
    ]
    if scenario.robot.estimator is not None:
        lines.append(f"estimator = {_toml_str(scenario.robot.estimator)}")
    lines += [
        "[gps]",
        f"port = {_toml_str(str(gps_path))}",
        "[compass]",
        f"port = {_toml_str(str(compass_path))}",
        "[base]",
        f"host = {_toml_str(base_host)}",
        f"port = {base_port}",
        f"wheel_factor = {scenario.configured_wheel_factor!r}",
        "[vehicle]",
        f"antenna_m = [{ax!r}, {ay!r}]",
        "[server]",
        f"listen = {_toml_str(listen)}",
    ]
    if calibration_file is not None:
        lines += ["[calibration]", f"file = {_toml_str(calibration_file)}"]
    if state_dir is not None:
        lines += ["[state]", f"dir = {_toml_str(state_dir)}"]
    return "\n".join(lines) + "\n"


def write_atomically(path: Path, text: str) -> None:
    """Temp file, fsync, rename: a reader never sees half a file."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


class WorldHost:
    """Start with `await start()`, stop with `await stop()`; the world runs in between.

    `directory` holds the device symlinks `gps` and `compass`. `world` may be given (tests); by
    default it is built from the scenario with the compass's mounting misalignment applied, as
    in the simulated robot. `utc_at_t0_s`: the receiver's UTC time of day at the world's start
    (None: the MB100 emulator's default, 10:00).
    """

    def __init__(
        self,
        scenario: Scenario,
        directory: Path,
        *,
        world: World | None = None,
        base_host: str = "127.0.0.1",
        base_port: int = 0,
        utc_at_t0_s: float | None = None,
    ) -> None:
        self.scenario = scenario
        self.directory = Path(directory)
        self.world = world if world is not None else World(scenario, apply_mount=True)
        params = Mb100Params() if utc_at_t0_s is None else Mb100Params(utc_at_t0_s=utc_at_t0_s)
        self.gps = GpsEmulator(
            self.world,
            self.directory / "gps",
            params,
            rtcm_timeout_s=scenario.sensors.rtcm_timeout_s,
            true_time_s=lambda: self.world.t,
        )
        self.compass = CompassEmulator(self.world, self.directory / "compass")
        self.base = RobuboxEmulator(
            EmulatorConfig(
                host=base_host,
                port=base_port,
                base=BaseConfig(
                    wheel_factor=scenario.vehicle.wheel_factor,
                    forget_silent_after_s=FORGET_SILENT_CLIENTS_S,
                ),
            ),
            model=self.world,
            clock=lambda: self.world.t,
            advance_model=False,
        )
        self.faults = FaultInjector(
            scenario.faults, self.gps, self.compass, self.base, seed=scenario.seed
        )
        self.t0_monotonic_s = 0.0
        #: Put before the host's log lines (a fleet's world names the robot).
        self.log_prefix = ""
        self._stops = 0
        self._ticker: asyncio.Task[None] | None = None

    @property
    def gps_path(self) -> Path:
        return self.gps.link_path

    @property
    def compass_path(self) -> Path:
        return self.compass.link_path

    @property
    def base_address(self) -> tuple[str, int]:
        return self.base.address

    async def start(self, *, clock: bool = True) -> None:
        """Bring the three devices up and start the world's clock (`clock=False`: the caller
        advances the world itself with `advance`, as a fleet's world does for all its robots)."""
        self.directory.mkdir(parents=True, exist_ok=True)
        await self.gps.start()
        await self.compass.start()
        await self.base.start()
        self.t0_monotonic_s = time.monotonic()
        if clock:
            self._ticker = asyncio.create_task(self._tick(), name="world")

    def advance(self, t_s: float) -> None:
        """Step the world to t_s (world seconds), injecting the faults as it passes them."""
        world = self.world
        while world.t + 0.005 <= t_s:
            world.step()
            self.faults.update(world.t)
        counters = self.base.base.counters
        if counters.watchdog_stops != self._stops:
            self._stops = counters.watchdog_stops
            # Warning level: the operator of a crash test wants to see the base act.
            log.warning(
                "%srobuBOX watchdog: no command for %.1f s at t = %.2f s, wheels stopped",
                self.log_prefix,
                self.base.config.base.watchdog_s,
                world.t,
            )

    async def _tick(self) -> None:
        t0 = self.t0_monotonic_s
        while True:
            self.advance(time.monotonic() - t0)
            await asyncio.sleep(TICK_S)

    def robot_toml(
        self,
        listen: str = DEFAULT_LISTEN,
        calibration_file: str | None = None,
        state_dir: str | None = None,
    ) -> str:
        host, port = self.base_address
        return robot_toml_text(
            self.scenario,
            self.gps_path,
            self.compass_path,
            host,
            port,
            listen,
            calibration_file,
            state_dir,
        )

    async def stop(self) -> None:
        if self._ticker is not None:
            self._ticker.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._ticker
            self._ticker = None
        await self.faults.close()
        await self.base.stop()
        await self.gps.stop()
        await self.compass.stop()
