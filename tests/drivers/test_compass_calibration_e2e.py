"""The shared World behind both emulators, read by both drivers over ptys, feeding sensor
calibration mode: the mounting misalignment is found from the bytes alone."""

from __future__ import annotations

import asyncio
import math
import time
from pathlib import Path

import pytest

from altar.drivers.compass_os5000 import Os5000Config, Os5000Driver
from altar.drivers.gps_mb100 import Mb100Config, Mb100Driver
from altar.drivers.serial_port import Received
from altar.estimation.calibration import CalibrationMode, CompassCalibration, MirrorVerdict
from altar.geo import compass_deg_to_heading_rad
from altar.nmea import Ohpr, PashrPos
from altar.sim.compass_emulator import CompassEmulator
from altar.sim.gps_emulator import GpsEmulator
from altar.sim.scenario import parse_scenario
from altar.sim.world import World

MOUNT_DEG = 5.0


def test_calibration_mode_finds_the_mount_offset_through_the_bytes(tmp_path: Path) -> None:
    scenario = parse_scenario(
        {
            "name": "calibration",
            "waypoints": [[0, 0], [200, 0]],
            "seed": 3,
            "sensors": {"mag_mount_deg": MOUNT_DEG, "mag_noise_deg": 0.3, "gps_noise_m": 0.01},
        }
    )
    world = World(scenario, apply_mount=True)
    world.set_command(2.5, 0.0)  # straight on, above 2 m/s once accelerated
    mode = CalibrationMode()
    cal = CompassCalibration()  # table 6.6: the emulator's default distortion
    latest_mag: list[float] = []
    statuses = []

    def on_compass(r: Received) -> None:
        if isinstance(r.sentence, Ohpr) and r.sentence.mx is not None:
            latest_mag.append(cal.heading_rad(r.sentence.mx, r.sentence.my, calibration_mode=True))  # type: ignore[arg-type]

    def on_gps(r: Received) -> None:
        s = r.sentence
        if isinstance(s, PashrPos) and latest_mag and s.speed_mps is not None:
            gps = compass_deg_to_heading_rad(s.course_deg or 0.0)
            statuses.append(mode.update(gps, s.speed_mps, latest_mag[-1]))

    async def main() -> None:
        gps_emu = GpsEmulator(world, tmp_path / "gps")
        mag_emu = CompassEmulator(world, tmp_path / "mag")
        gps = Mb100Driver(Mb100Config(str(tmp_path / "gps"), listen_only=True), time.monotonic)
        mag = Os5000Driver(Os5000Config(str(tmp_path / "mag"), listen_only=True), time.monotonic)
        gps.add_listener(on_gps)
        mag.add_listener(on_compass)
        async with gps_emu, mag_emu, gps, mag:
            t0 = time.monotonic()
            # the world runs at 3× real time until a full 60-reading window is done
            while time.monotonic() - t0 < 8.0:
                world.advance(3.0 * (time.monotonic() - t0))
                if statuses and statuses[-1].offset is not None:
                    break
                await asyncio.sleep(0.01)

    asyncio.run(asyncio.wait_for(main(), 15.0))
    assert statuses, "no GPS sentence came through"
    final = statuses[-1]
    assert final.offset is not None, final
    assert final.mirror is not MirrorVerdict.MIRRORED
    assert math.degrees(final.offset.offset_rad) == pytest.approx(MOUNT_DEG, abs=0.5)
