"""The simulated world behind byte-level device emulators, and the robot.toml that points at them.

What `altar robot --config` sees on a real robot: an MB100 and an OS5000 on serial ports (here
pseudo-terminals) and a robuBOX on UDP (here loopback), all emulated from one `World` advanced in
wall time. Tests and benchmarks of the hardware launcher start it in their own process and the
launcher in another, so the robot under test runs exactly as on hardware.
"""

from __future__ import annotations

import asyncio
import contextlib
import time
from collections.abc import AsyncIterator
from dataclasses import dataclass
from pathlib import Path

from altar.sim.compass_emulator import CompassEmulator
from altar.sim.gps_emulator import GpsEmulator
from altar.sim.robubox_base import BaseConfig
from altar.sim.robubox_emulator import EmulatorConfig, RobuboxEmulator
from altar.sim.world import World

#: How often the world is advanced to the wall clock (s).
TICK_S = 0.01


@dataclass(frozen=True, slots=True)
class EmulatedHardware:
    """The running devices: the robot.toml for them, and the wall time the world started at."""

    config: Path
    t0_monotonic_s: float


def robot_toml(world: World, directory: Path, base_host: str, base_port: int) -> str:
    """A robot.toml for the emulated devices (the antenna as the scenario's truth)."""
    lat, lon = world.scenario.origin
    ax, ay = world.scenario.sensors.gps_antenna_m
    return (
        f"[mission]\norigin = {{ lat = {lat}, lon = {lon} }}\n"
        f'[gps]\nport = "{directory / "gps"}"\n'
        f'[compass]\nport = "{directory / "compass"}"\n'
        f'[base]\nhost = "{base_host}"\nport = {base_port}\n'
        f"[vehicle]\nantenna_m = [{ax}, {ay}]\n"
        f'[server]\nlisten = "127.0.0.1:0"\n'
    )


@contextlib.asynccontextmanager
async def emulated_hardware(world: World, directory: Path) -> AsyncIterator[EmulatedHardware]:
    """Start the three emulators on `world` (ptys in `directory`, UDP on 127.0.0.1), advance the
    world in wall time, write `directory/robot.toml`; stop everything on exit."""
    gps = GpsEmulator(world, directory / "gps")
    compass = CompassEmulator(world, directory / "compass")
    base = RobuboxEmulator(
        EmulatorConfig(port=0, base=BaseConfig()),
        model=world,
        clock=lambda: world.t,
        advance_model=False,
    )
    await gps.start()
    await compass.start()
    await base.start()
    t0 = time.monotonic()

    async def tick() -> None:
        while True:
            world.advance(time.monotonic() - t0)
            await asyncio.sleep(TICK_S)

    ticker = asyncio.create_task(tick())
    try:
        host, port = base.address
        config = directory / "robot.toml"
        config.write_text(robot_toml(world, directory, host, port), encoding="utf-8")
        yield EmulatedHardware(config, t0)
    finally:
        ticker.cancel()
        await base.stop()
        await gps.stop()
        await compass.stop()
