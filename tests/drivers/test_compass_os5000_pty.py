"""OS5000 driver ⇄ emulator over a real pty: dialogue, query-first, baud, unplug/replug."""

from __future__ import annotations

import asyncio
import math
import time
from collections.abc import Awaitable, Callable
from dataclasses import dataclass
from pathlib import Path

from altar.drivers.compass_os5000 import Os5000Config, Os5000Driver
from altar.drivers.serial_port import Received
from altar.estimation.calibration import CompassCalibration
from altar.geo import compass_deg_to_heading_rad, wrap_angle
from altar.nmea import Ohpr, OhprLayout
from altar.sim.compass_emulator import CompassEmulator, Os5000Params

HEADING_DEG = 123.4


@dataclass(frozen=True)
class Reading:
    t_s: float
    heading_deg: float
    degauss_deg: float = 0.0


class FakeWorld:
    def __init__(self) -> None:
        self.queue: list[Reading] = []
        self.k = 0

    def pop_compass(self) -> list[Reading]:
        out, self.queue = self.queue, []
        return out

    async def run(self) -> None:
        while True:
            self.queue.append(Reading(self.k * 0.05, HEADING_DEG))
            self.k += 1
            await asyncio.sleep(0.05)


async def until(cond: Callable[[], bool], timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if cond():
            return True
        await asyncio.sleep(0.01)
    return cond()


def run(
    tmp_path: Path,
    params: Os5000Params,
    config: dict[str, object],
    body: Callable[[CompassEmulator, Os5000Driver, list[Received]], Awaitable[None]],
) -> None:
    async def main() -> None:
        world = FakeWorld()
        feeder = asyncio.create_task(world.run())
        emu = CompassEmulator(world, tmp_path / "ttyCompass", params)
        cfg = Os5000Config(
            path=str(tmp_path / "ttyCompass"), reply_timeout_s=0.5, reopen_interval_s=0.1, **config
        )  # type: ignore[arg-type]
        drv = Os5000Driver(cfg, time.monotonic)
        got: list[Received] = []
        drv.add_listener(got.append)
        try:
            async with emu, drv:
                await body(emu, drv, got)
        finally:
            feeder.cancel()

    asyncio.run(asyncio.wait_for(main(), 15.0))


def test_configured_compass_is_only_queried_and_heading_comes_back(tmp_path: Path) -> None:
    async def body(emu: CompassEmulator, drv: Os5000Driver, got: list[Received]) -> None:
        assert await drv.wait_configured(5.0)
        assert drv.written == [] and emu.device.flash_writes == 0, drv.status.config
        assert drv.status.config == "*=2; X=65; R=20"
        assert await until(lambda: len(got) > 3, 2.0)
        s = got[-1].sentence
        assert isinstance(s, Ohpr) and s.heading_deg == HEADING_DEG
        # raw Mx/My through table 6.6 give the heading back (internal convention)
        theta = CompassCalibration().heading_rad(s.mx, s.my)  # type: ignore[arg-type]
        want = compass_deg_to_heading_rad(HEADING_DEG)
        assert abs(wrap_angle(theta - want)) < math.radians(0.05)

    run(tmp_path, Os5000Params(), {}, body)


def test_wrong_settings_are_written_once_and_baud_waits_for_power_cycle(tmp_path: Path) -> None:
    params = Os5000Params(output_format=1, mask=15, rate=10)
    layout = OhprLayout.from_names("heading,mx,my,mz,ax,ay,az")

    async def body(emu: CompassEmulator, drv: Os5000Driver, got: list[Received]) -> None:
        assert await drv.wait_configured(8.0)
        assert drv.written == ["*=2", "X=321", "R=20", "B=6"], drv.status.config
        assert emu.device.values["X"] == 321 and emu.device.values["*"] == 2
        assert drv.needs_power_cycle and "power cycle" in drv.status.config
        assert emu.device.baud_active == 3  # still 19 200 until power cycle
        assert await until(lambda: len(got) > 3, 2.0)
        s = got[-1].sentence
        assert isinstance(s, Ohpr) and s.az_g == 1.0 and s.mx is not None
        writes = emu.device.flash_writes
        # unplug/replug: the compass restarts, the driver reconfigures, nothing rewritten
        emu.unplug()
        assert await until(lambda: not drv.status.connected, 3.0)
        emu.replug()
        n = len(got)
        assert await until(lambda: len(got) > n + 3, 5.0)
        assert drv.status.opens == 2 and emu.device.flash_writes == writes

    run(tmp_path, params, {"layout": layout, "target_baudrate": 115200}, body)


def test_listen_only_never_talks(tmp_path: Path) -> None:
    async def body(emu: CompassEmulator, drv: Os5000Driver, got: list[Received]) -> None:
        assert await drv.wait_configured(3.0)
        assert await until(lambda: len(got) > 3, 2.0)
        assert emu.device.flash_writes == 0 and drv.status.config == "listen only"
        assert drv.status.bad_sentences == 0

    run(tmp_path, Os5000Params(), {"listen_only": True}, body)
