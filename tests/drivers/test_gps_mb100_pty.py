"""MB100 driver ⇄ emulator over a real pty: query-first setup, fallback, unplug/replug."""

from __future__ import annotations

import asyncio
import itertools
import time
from collections.abc import Awaitable, Callable
from dataclasses import dataclass
from pathlib import Path

from altar.drivers.gps_mb100 import Mb100Config, Mb100Driver
from altar.drivers.serial_port import Received
from altar.nmea import Fix, PashrPos
from altar.sim.gps_emulator import GpsEmulator, Mb100Params

LAT, LON = 57.0147123456, 9.9860987654


@dataclass(frozen=True)
class FakeFix:
    t_fix_s: float
    lat_deg: float = LAT
    lon_deg: float = LON
    alt_m: float = 42.0
    speed_mps: float = 1.5
    course_deg: float = 270.0
    position_mode: int = 3
    satellites: int = 12


class FakeWorld:
    """pop_gps() like altar.sim.world.World, fed at 20 Hz in real time by `run()`."""

    def __init__(self) -> None:
        self.queue: list[FakeFix] = []
        self.k = 0

    def pop_gps(self) -> list[FakeFix]:
        out, self.queue = self.queue, []
        return out

    async def run(self) -> None:
        while True:
            self.queue.append(FakeFix(self.k * 0.05))
            self.k += 1
            await asyncio.sleep(0.05)


def clock() -> float:
    return 5000.0 + time.monotonic()  # an injected clock with its own epoch


async def until(cond: Callable[[], bool], timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if cond():
            return True
        await asyncio.sleep(0.01)
    return cond()


def run(
    tmp_path: Path,
    params: Mb100Params,
    config: dict[str, object],
    body: Callable[[GpsEmulator, Mb100Driver, list[Received]], Awaitable[None]],
) -> None:
    async def main() -> None:
        world = FakeWorld()
        feeder = asyncio.create_task(world.run())
        emu = GpsEmulator(world, tmp_path / "ttyGPS", params)
        cfg = Mb100Config(
            path=str(tmp_path / "ttyGPS"),
            probe_s=0.4,
            reply_timeout_s=0.5,
            reset_wait_s=0.1,
            reopen_interval_s=0.1,
            **config,
        )  # type: ignore[arg-type]
        drv = Mb100Driver(cfg, clock)
        got: list[Received] = []
        drv.add_listener(got.append)
        try:
            async with emu, drv:
                await body(emu, drv, got)
        finally:
            feeder.cancel()

    asyncio.run(asyncio.wait_for(main(), 15.0))


def test_already_configured_board_is_left_alone(tmp_path: Path) -> None:
    async def body(emu: GpsEmulator, drv: Mb100Driver, got: list[Received]) -> None:
        assert await drv.wait_configured(5.0)
        assert "nothing written" in drv.status.config, drv.status.config
        assert emu.device.flash_writes == 0
        assert [c[:10] for c in drv.commands_sent] == [b"$PASHQ,PRT"]  # only a query
        n = len(got)
        assert await until(lambda: len(got) >= n + 5, 3.0)
        r = got[-1]
        assert isinstance(r.sentence, PashrPos) and r.sentence.fix is Fix.RTK_FIXED
        assert abs(r.sentence.lat_deg - LAT) < 1e-9 and abs(r.sentence.lon_deg - LON) < 1e-9  # type: ignore[operator]
        assert abs(r.sentence.speed_mps - 1.5) < 1e-3  # type: ignore[operator]
        assert abs(r.t_rx_s - clock()) < 1.0  # stamped with the injected clock
        assert not drv.is_stale() and drv.status.bad_sentences == 0

    run(tmp_path, Mb100Params(), {}, body)


def test_setup_sets_baud_and_falls_back_to_10_hz(tmp_path: Path) -> None:
    params = Mb100Params(pos_interval_s=None, max_rate_hz=10, baud_code=6)

    async def body(emu: GpsEmulator, drv: Mb100Driver, got: list[Received]) -> None:
        assert await drv.wait_configured(8.0)
        assert drv.rate_hz == 10, drv.status.config
        assert emu.device.baud_code == 9 and emu.device.pop_hz == 10
        assert "POP 20 NAK" in drv.status.config
        sent = [c.split(b"*")[0] for c in drv.commands_sent]
        assert sent == [
            b"$PASHQ,PRT,A",
            b"$PASHS,SPD,A,9",
            b"$PASHQ,PRT,A",
            b"$PASHS,POP,20",
            b"$PASHS,POP,10",
            b"$PASHS,NME,POS,A,ON,0.1",
        ]
        n = len(got)
        assert await until(lambda: len(got) >= n + 4, 3.0)
        utc = [r.sentence.utc_s for r in got[n:] if isinstance(r.sentence, PashrPos)]
        assert all(abs(b - a - 0.1) < 1e-6 for a, b in itertools.pairwise(utc))  # type: ignore[operator]

    run(tmp_path, params, {}, body)


def test_unplug_replug_and_bad_sentences(tmp_path: Path) -> None:
    async def body(emu: GpsEmulator, drv: Mb100Driver, got: list[Received]) -> None:
        assert await drv.wait_configured(5.0)
        assert await until(lambda: len(got) > 3, 2.0)
        emu.link.write(b"$PASHR,POS,3,12,1*00\r\n$GPGSV,1,1,00*79\r\n")
        assert await until(lambda: drv.status.bad_sentences >= 1, 2.0)
        assert drv.status.unsupported >= 1
        emu.unplug()
        assert await until(lambda: not drv.status.connected, 3.0)
        assert await until(drv.is_stale, 2.0)
        emu.replug()
        n = len(got)
        assert await until(lambda: len(got) > n + 3, 5.0)
        assert drv.status.opens == 2 and not drv.is_stale()
        assert drv.status.bad_sentences >= 1  # counts survive the reopen

    run(tmp_path, Mb100Params(), {}, body)


def test_listen_only_sends_nothing(tmp_path: Path) -> None:
    async def body(emu: GpsEmulator, drv: Mb100Driver, got: list[Received]) -> None:
        assert await drv.wait_configured(3.0)
        assert await until(lambda: len(got) > 3, 2.0)
        assert drv.commands_sent == [] and drv.status.config == "listen only"

    run(tmp_path, Mb100Params(), {"listen_only": True}, body)
