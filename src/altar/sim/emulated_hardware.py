"""The simulated world behind byte-level device emulators, and the robot.toml that points at them.

What `altar robot --config` sees on a real robot: an MB100 and an OS5000 on serial ports (here
pseudo-terminals) and a robuBOX on UDP (here loopback), all emulated from one `World` advanced in
wall time (`altar.sim.world_host.WorldHost`, what `altar world` runs). Tests and benchmarks of the
hardware launcher start it in their own process and the launcher in another, so the robot under
test runs exactly as on hardware.
"""

from __future__ import annotations

import contextlib
from collections.abc import AsyncIterator
from dataclasses import dataclass
from pathlib import Path

from altar.sim.world import World
from altar.sim.world_host import WorldHost, write_atomically


@dataclass(frozen=True, slots=True)
class EmulatedHardware:
    """The running devices: the robot.toml for them, the wall time the world started at, and
    the host (its emulators, for tests that inject faults)."""

    config: Path
    t0_monotonic_s: float
    host: WorldHost


@contextlib.asynccontextmanager
async def emulated_hardware(
    world: World, directory: Path, listen: str = "127.0.0.1:0"
) -> AsyncIterator[EmulatedHardware]:
    """Start the three emulators on `world` (ptys in `directory`, UDP on 127.0.0.1), advance the
    world in wall time, write `directory/robot.toml`; stop everything on exit."""
    host = WorldHost(world.scenario, directory, world=world)
    await host.start()
    try:
        config = directory / "robot.toml"
        write_atomically(config, host.robot_toml(listen))
        yield EmulatedHardware(config, host.t0_monotonic_s, host)
    finally:
        await host.stop()
