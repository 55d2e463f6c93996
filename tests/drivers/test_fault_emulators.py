"""The emulators' fault switches (altar.sim.fault_injector): line noise that no sentence survives,
RTK float, silence, the unplug of a pty, and the stale bytes a dead reader leaves on a pty."""

from __future__ import annotations

import asyncio
import os
import random
from dataclasses import dataclass
from pathlib import Path

from altar.nmea import NmeaDecoder, PashrPos
from altar.sim.compass_emulator import CompassEmulator
from altar.sim.fault_injector import FaultInjector, line_noise
from altar.sim.faults import parse_faults
from altar.sim.gps_emulator import GpsEmulator
from altar.sim.pty_link import PtyLink
from altar.sim.robubox_emulator import EmulatorConfig, RobuboxEmulator


@dataclass(frozen=True)
class Fix:
    t_fix_s: float
    lat_deg: float = 57.0147
    lon_deg: float = 9.986
    alt_m: float = 42.0
    speed_mps: float = 1.0
    course_deg: float = 90.0
    position_mode: int = 3
    satellites: int = 12


class Source:
    def __init__(self) -> None:
        self.k = 0

    def pop_gps(self) -> list[Fix]:
        self.k += 1
        return [Fix(self.k * 0.05)]


def test_line_noise_never_makes_a_sentence() -> None:
    noise = line_noise(random.Random(3))
    data = b"".join(noise(b"$PASHR,POS,3,12,100000.00,..." * 10) for _ in range(300))
    assert b"$" not in data
    d = NmeaDecoder()
    assert not [e for e in d.feed(data) if isinstance(e, PashrPos)]


def _read_all(fd: int) -> bytes:
    out = b""
    while True:
        try:
            chunk = os.read(fd, 65536)
        except BlockingIOError:
            return out
        if not chunk:
            return out
        out += chunk


def test_float_silence_and_unplug_through_the_injector(tmp_path: Path) -> None:
    async def main() -> None:
        gps = GpsEmulator(Source(), tmp_path / "gps", poll_s=0.001)
        faults = parse_faults(
            {
                "gps": [
                    {"kind": "float", "at_s": 1.0, "for_s": 1.0},
                    {"kind": "silence", "at_s": 3.0, "for_s": 1.0},
                    {"kind": "unplug", "at_s": 5.0, "for_s": 1.0},
                ]
            }
        )

        compass = CompassEmulator(Source(), tmp_path / "compass")  # type: ignore[arg-type]
        inj = FaultInjector(faults, gps, compass, RobuboxEmulator(EmulatorConfig(port=0)))
        await gps.start()
        fd = os.open(tmp_path / "gps", os.O_RDONLY | os.O_NONBLOCK | os.O_NOCTTY)
        decoder = NmeaDecoder()

        async def sentences() -> list[PashrPos]:
            got: list[PashrPos] = []
            for _ in range(2000):  # bounded: a few fixes, or silence for 2000 polls
                await asyncio.sleep(0.001)
                got += [e for e in decoder.feed(_read_all(fd)) if isinstance(e, PashrPos)]
                if len(got) >= 3:
                    break
            return got

        try:
            inj.update(0.5)
            assert {p.mode for p in await sentences()} == {3}
            inj.update(1.0)
            assert gps.force_float
            got = await sentences()
            assert got and got[-1].mode == 2
            inj.update(3.0)
            _read_all(fd)
            assert gps.muted and not await _heard(fd)
            inj.update(5.0)
            assert not gps.muted and not (tmp_path / "gps").exists()  # unplugged
            inj.update(6.0)
            assert (tmp_path / "gps").is_symlink()  # plugged back in, a new pty
            kinds = [(e.fault.kind, e.started) for e in inj.events]
            assert kinds == [
                (k, on) for k in ("float", "silence", "unplug") for on in (True, False)
            ]
        finally:
            os.close(fd)
            await gps.stop()

    async def _heard(fd: int) -> bool:
        for _ in range(50):
            await asyncio.sleep(0.002)
            if _read_all(fd):
                return True
        return False

    asyncio.run(main())


def test_bytes_nobody_reads_are_dropped_after_the_timeout(tmp_path: Path) -> None:
    async def main() -> None:
        link = PtyLink(tmp_path / "dev", lambda data: None)
        link.unread_timeout_s = 0.02
        link.open()
        try:
            for _ in range(2000):  # bounded: until the link gives up on its reader
                link.write(b"$GPXXX,stale*00\r\n")
                await asyncio.sleep(0.001)
                if link.dropped_bytes:
                    break
            assert link.dropped_bytes > 0
            link.write(b"$GPXXX,fresh*00\r\n")
            fd = os.open(tmp_path / "dev", os.O_RDONLY | os.O_NONBLOCK | os.O_NOCTTY)
            try:
                data = _read_all(fd)
            finally:
                os.close(fd)
            assert data.endswith(b"fresh*00\r\n") and len(data) < 1024
        finally:
            link.close()

    asyncio.run(main())
