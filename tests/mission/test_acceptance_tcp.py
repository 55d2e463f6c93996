"""The moved harness end to end, on its shortest test: appendix B test 2 over TCP against a
simulated `altar robot` child process, with an override merged into its world (≈ 10 s wall)."""

from __future__ import annotations

import asyncio
import tomllib

from altar.estimation.calibration import CompassCalibration, dump_calibration
from altar.mission import acceptance
from altar.mission.table81 import evaluate, format_table, requirements


def test_test2_over_tcp_with_an_override(tmp_path):
    over = tmp_path / "over.toml"
    over.write_text("[sensors]\ngps_noise_m = 0.005\n")
    world = acceptance.worlds(over)["test2"]
    # Test 2 loads test 1's calibration file (mode 3): here the one it would find, written ahead.
    calibration = tmp_path / "calibration.toml"
    mount = world.scenario.sensors.mag_mount_deg
    calibration.write_text(
        dump_calibration(CompassCalibration(heading_offset_deg=mount, source="test 1 stand-in"))
    )

    async def go():
        return await acceptance.run_test(
            "test2",
            world,
            tmp_path,
            5.0,
            calibration,
            acceptance.BODIES["test2"],
            "default",
        )

    record = asyncio.run(asyncio.wait_for(go(), 120.0))
    # The robot ran the merged world, written next to its log.
    ran = tomllib.loads((tmp_path / "test2.toml").read_text())
    assert ran["sensors"]["gps_noise_m"] == 0.005 and ran["sensors"]["mag_noise_deg"] == 0.5
    evaluate(record, tmp_path / "test2.csv", tmp_path / "test2")
    m = record.metrics
    assert m["reached"] and m["wheel_reversals"] == 0 and m["safety_stop"] is False
    assert m["stop_error_m"] <= 0.055
    assert m["origin"] == {"lat": 57.0147, "lon": 9.986}
    assert record.read_back_after_clear == 0 and record.waypoints_read_back
    assert (tmp_path / "test2" / "xte.png").stat().st_size > 1000
    rows = requirements(record, record, 5.0)
    assert "r.3" in format_table({"default": rows})
