"""The flight recorder's cost: CPU seconds per robot second of `altar robot` with and without
recording (same scenario, same time scale, one process), and the recording's MB per hour."""

from __future__ import annotations

import asyncio
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

from altar.client import MccClient
from altar.control.chain import MODE_AUTO, ChainParams, OnboardChain
from altar.estimation.fusion import FusionEstimator
from altar.estimation.measurements import (
    HeadingMeasurement,
    OdometryMeasurement,
    PositionMeasurement,
)
from altar.geo import LocalFrame
from altar.guidance.registry import make_controller
from altar.planning.route import Route
from altar.recorder.chain_tap import RecordingChain
from altar.recorder.mcap_sink import McapSink
from altar.recorder.recorder import Recorder
from altar.recorder.robot import LineSplitter, RecordOptions
from altar.runtime.simulated import SimulatedRobot, SimulatedRobotOptions
from altar.sim.emulated_hardware import emulated_hardware
from altar.sim.scenario import parse_scenario
from altar.sim.world import World
from bench.table import print_table

SCALE = 5.0
WALL_S = 6.0
#: Interleaved pairs; the machine is shared, so the least-disturbed run (min) of each side is
#: compared as well as the medians.
REPEATS = 5
HARDWARE_S = 8.0
SCENARIO = parse_scenario(
    {
        "name": "bench-recorder",
        "origin": {"lat": 57.0147, "lon": 9.986},
        "waypoints": [[0, 0], [60, 0], [60, 40], [0, 40]],
        "controller": "default",
    }
)


async def _run(record: Path | None) -> tuple[float, float]:
    """(CPU s per robot s, robot s) of a route driven in auto for WALL_S wall seconds."""
    options = SimulatedRobotOptions(
        SCENARIO,
        time_scale=SCALE,
        listen_port=0,
        calibrated=True,
        record=RecordOptions(path=record) if record is not None else None,
    )
    robot = SimulatedRobot(options)
    await robot.start()
    try:
        c = await MccClient.connect("127.0.0.1", robot.port)
        frame = LocalFrame.at(*SCENARIO.origin)
        for x, y in SCENARIO.waypoints:
            await c.add_waypoint(*frame.to_latlon(x, y))
        await c.set_mode(1)
        cpu0, t0 = time.process_time(), robot.clock.now()
        await asyncio.sleep(WALL_S)
        cpu, robot_s = time.process_time() - cpu0, robot.clock.now() - t0
        await c.close()
    finally:
        await robot.stop()
    return cpu / robot_s, robot_s


def _proc_cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


async def _hardware_run(record: bool, d: Path) -> tuple[float, float]:
    """`altar robot --config` (the real launcher, drivers and runtime) in its own process
    against the device emulators in this one: its CPU s per robot s (wall, time scale 1) while
    an MCC drives it by hand, and the MB per hour it recorded."""
    sc = parse_scenario({"origin": {"lat": 57.0147, "lon": 9.986}, "waypoints": [[0, 0], [9, 0]]})
    world = World(sc)
    async with emulated_hardware(world, d) as hw:
        config, t0 = hw.config, hw.t0_monotonic_s
        args = [sys.executable, "-m", "altar", "robot", "--config", str(config)]
        if not record:
            args.append("--no-record")
        proc = await asyncio.create_subprocess_exec(
            *args, stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.DEVNULL
        )
        try:
            assert proc.stdout is not None
            line = b""
            while b"MCC port open" not in line:
                line = await asyncio.wait_for(proc.stdout.readline(), 30)
                if not line:
                    raise RuntimeError("altar robot --config did not start")
            c = await MccClient.connect("127.0.0.1", int(line.decode().rsplit(":", 1)[1]))
            await asyncio.sleep(1.0)  # past start-up
            cpu0, w0 = _proc_cpu_s(proc.pid), time.monotonic()
            while time.monotonic() - w0 < HARDWARE_S:
                await c.drive(0.4, 0.05)
                await asyncio.sleep(0.2)
            cpu, robot_s = _proc_cpu_s(proc.pid) - cpu0, time.monotonic() - w0
            await c.close()
            proc.terminate()
            await asyncio.wait_for(proc.wait(), 60)  # a loaded shared disk can make the fsync slow
        finally:
            if proc.returncode is None:
                proc.kill()
                await proc.wait()
    files = list((d / "logs").glob("*.mcap"))
    mb = sum(f.stat().st_size for f in files) / 1e6
    for f in files:
        f.unlink()
    return cpu / robot_s, mb / (time.monotonic() - t0) * 3600.0


_GPS_LINE = (
    b"$PASHR,POS,0,12,120000.00,5700.0000,N,01000.0000,E,00050.00,,090.0,001.00,+000.00,"
    b"1.0,0.9,0.5,0.6,FW01*1F\r\n"
)
_COMPASS_LINE = b"$OHPR,090.0,0.5,0.2,22.1,0.1,0.2,0.3,0.4*3A\r\n"


def _cycle_us(record: bool, d: Path, n: int = 2000) -> float:
    """CPU µs per control cycle of the onboard chain fed one hardware-like cycle (a fix, a
    compass reading, odometry, and with the recorder also the UTC reading, two NMEA lines and
    five PURE telegrams): the recorder's own cost, without the machine's noise."""
    route = Route()
    route.add(0.0, 0.0)
    route.add(1000.0, 0.0)
    chain = OnboardChain(make_controller("default"), FusionEstimator(), route, ChainParams())
    rec = None
    if record:
        rec = Recorder([McapSink(d / f"cycle{time.time_ns()}.mcap")], LocalFrame.at(57.0, 10.0))
        chain = RecordingChain.adopt(chain, rec)
        gps, compass = LineSplitter(rec, "gps"), LineSplitter(rec, "compass")
    chain.set_mode(MODE_AUTO)
    t0 = time.process_time()
    for i in range(n):
        t = i * 0.05
        chain.on_position(PositionMeasurement(t, t, 0.01, 1.0, 0.0, 3, 12), t)
        chain.on_heading(HeadingMeasurement(t, 0.0), t)
        chain.on_odometry(OdometryMeasurement(t, 1.0, 1.0), t)
        if rec is not None:
            rec.chain_input("utc", t, {"utc_day_s": 43200.0 + t})
            gps(t, "rx", _GPS_LINE)
            compass(t, "rx", _COMPASS_LINE)
            for k in range(5):
                rec.raw("base", t, "rx" if k else "tx", bytes(range(20)))
            rec.gps_fix(t, 57.0, 10.0, 3)
        chain.step(t)
    cost = (time.process_time() - t0) / n * 1e6
    if rec is not None:
        rec.close()
    return cost


def _rows(base: list[float], rec: list[float], base_name: str, rec_name: str) -> list[list[object]]:
    b_min, b_med = min(base), statistics.median(base)
    r_min, r_med = min(rec), statistics.median(rec)
    return [
        [base_name, b_min, b_med, max(base), 1.0, 1.0],
        [rec_name, r_min, r_med, max(rec), r_min / b_min, r_med / b_med],
    ]


def main() -> None:
    plain: list[float] = []
    recorded: list[float] = []
    mb_per_h: list[float] = []
    with tempfile.TemporaryDirectory() as d:
        for i in range(REPEATS):  # interleaved, so machine load hits both alike
            plain.append(asyncio.run(_run(None))[0])
            path = Path(d) / f"run{i}.mcap"
            cost, robot_s = asyncio.run(_run(path))
            recorded.append(cost)
            mb_per_h.append(path.stat().st_size / 1e6 / robot_s * 3600.0)
    print_table(
        f"simulated altar robot (runtime, drivers and emulators in one process) CPU s per "
        f"robot s, time scale {SCALE:g}, {WALL_S:g} s wall each (goal: ratio ≤ 1.10)",
        ["run", "min", "median", "max", "ratio of mins", "ratio of medians"],
        _rows(plain, recorded, "without recording (baseline)", "with --record"),
    )
    hw_plain: list[float] = []
    hw_rec: list[float] = []
    hw_mb: list[float] = []
    with tempfile.TemporaryDirectory() as d:
        for _ in range(REPEATS):
            hw_plain.append(asyncio.run(_hardware_run(False, Path(d)))[0])
            cost, mb = asyncio.run(_hardware_run(True, Path(d)))
            hw_rec.append(cost)
            hw_mb.append(mb)
    print_table(
        f"altar robot --config (its own process, the emulators outside it) CPU s per robot s, "
        f"{HARDWARE_S:g} s driven by hand each (goal: ratio ≤ 1.10)",
        ["run", "min", "median", "max", "ratio of mins", "ratio of medians"],
        _rows(hw_plain, hw_rec, "--no-record (baseline)", "recording (the default)"),
    )
    with tempfile.TemporaryDirectory() as d:
        alone = [_cycle_us(False, Path(d)) for _ in range(REPEATS)]
        recorded_us = [_cycle_us(True, Path(d)) for _ in range(REPEATS)]
    own = min(recorded_us) - min(alone)
    share = own * 20 / 1e6 / statistics.median(hw_plain)  # 20 control cycles per robot second
    print_table(
        "the recorder's own CPU per control cycle (chain fed a hardware-like cycle, in process)",
        ["run", "min µs", "median µs", "max µs"],
        [
            ["chain alone", min(alone), statistics.median(alone), max(alone)],
            ["chain recorded", min(recorded_us), statistics.median(recorded_us), max(recorded_us)],
            [
                f"recorder: {own:.0f} µs per cycle = {share:.1%} of altar robot --config's CPU",
                "",
                "",
                "",
            ],
        ],
    )
    print_table(
        "recording size (zstd chunks closed every 0.5 s)",
        ["run", "min", "median", "max"],
        [
            [
                "simulated robot (with the true pose), MB per robot hour",
                min(mb_per_h),
                statistics.median(mb_per_h),
                max(mb_per_h),
            ],
            ["altar robot --config, MB per hour", min(hw_mb), statistics.median(hw_mb), max(hw_mb)],
        ],
    )


if __name__ == "__main__":
    main()
