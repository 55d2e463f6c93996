"""The flight recorder's cost: CPU seconds per robot second of `altar robot` with and without
recording (same scenario, same time scale), and the recording's MB per hour.

The machine is shared (2 cores, several developers): a run's CPU moves by ±10 % with the load,
so runs one after another (even interleaved) gave ratios from 1.03 to 1.41 for the same code.
Each pair therefore runs its two robots *at the same time*, one recording and one not, each in
its own process with its own device emulators: both see the same load, and the ratio of their
CPU is what is compared (median over the pairs, with the spread). An A/A pair (no recording on
either side) measures what the method itself leaves: its ratios should sit around 1.
CPU is each robot process's on-CPU time from /proc (schedstat: ns, all its threads).
"""

from __future__ import annotations

import asyncio
import contextlib
import os
import statistics
import sys
import tempfile
import time
from collections.abc import Awaitable
from pathlib import Path
from typing import TypeVar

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

T = TypeVar("T")

#: Pairs of simultaneous runs (recording vs not), and A/A pairs (neither records).
PAIRS = 5
AA_PAIRS = 2
HARDWARE_S = 8.0
SCALE = 5.0
SIM_WALL_S = 6.0
SCENARIO_SPEC = {
    "name": "bench-recorder",
    "origin": {"lat": 57.0147, "lon": 9.986},
    "waypoints": [[0, 0], [60, 0], [60, 40], [0, 40]],
    "controller": "default",
}
#: A robot that does not stop on SIGTERM within this long is killed (its CPU is measured by
#: then; the recording it leaves is readable without its summary).
STOP_TIMEOUT_S = 30.0


def proc_cpu_s(pid: int) -> float:
    """On-CPU seconds of process `pid`, all its threads (ns resolution, unlike utime's ticks)."""
    total = 0
    for task in os.listdir(f"/proc/{pid}/task"):
        with contextlib.suppress(OSError):  # a thread that just ended
            total += int(Path(f"/proc/{pid}/task/{task}/schedstat").read_text().split()[0])
    return total / 1e9


async def _stop(proc: asyncio.subprocess.Process) -> None:
    if proc.returncode is None:
        proc.terminate()
        try:
            await asyncio.wait_for(proc.wait(), STOP_TIMEOUT_S)  # its final fsync on a busy disk
        except TimeoutError:
            proc.kill()
            await proc.wait()


async def _hardware_run(record: bool, d: Path) -> tuple[float, float]:
    """`altar robot --config` (the real launcher, drivers and runtime) in its own process
    against the device emulators in this one: its CPU s per robot s (wall, time scale 1) while
    an MCC drives it by hand, and the MB per hour it recorded."""
    sc = parse_scenario({"origin": {"lat": 57.0147, "lon": 9.986}, "waypoints": [[0, 0], [9, 0]]})
    world = World(sc)
    async with emulated_hardware(world, d) as hw:
        args = [sys.executable, "-m", "altar", "robot", "--config", str(hw.config)]
        if not record:
            args.append("--no-record")
        proc = await asyncio.create_subprocess_exec(
            *args, stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.DEVNULL
        )
        drain: asyncio.Task[None] | None = None
        try:
            assert proc.stdout is not None
            stdout = proc.stdout
            line = b""
            while b"MCC port open" not in line:
                line = await asyncio.wait_for(stdout.readline(), 30)
                if not line:
                    raise RuntimeError("altar robot --config did not start")

            async def read_rest() -> None:  # a full pipe would block the robot's prints
                while await stdout.readline():
                    pass

            drain = asyncio.create_task(read_rest())
            c = await MccClient.connect("127.0.0.1", int(line.decode().rsplit(":", 1)[1]))
            await asyncio.sleep(1.0)  # past start-up
            cpu0, w0 = proc_cpu_s(proc.pid), time.monotonic()
            while time.monotonic() - w0 < HARDWARE_S:
                await c.drive(0.4, 0.05)
                await asyncio.sleep(0.2)
            cpu, robot_s = proc_cpu_s(proc.pid) - cpu0, time.monotonic() - w0
            await c.close()
            ran_s = time.monotonic() - hw.t0_monotonic_s  # what the file covers, about
        finally:
            await _stop(proc)
            if drain is not None:
                drain.cancel()
    files = list((d / "logs").glob("*.mcap"))
    mb = sum(f.stat().st_size for f in files) / 1e6
    for f in files:
        f.unlink()
    return cpu / robot_s, mb / ran_s * 3600.0


async def _hardware_pair(
    a_records: bool, b_records: bool, swap: bool
) -> tuple[float, float, float]:
    """Two launchers at once: (A's CPU s per s, B's, B's MB per hour). `swap` starts B first
    (pairs alternate, so whatever starting first costs falls on both sides alike)."""
    with tempfile.TemporaryDirectory() as da, tempfile.TemporaryDirectory() as db:
        runs = [_hardware_run(a_records, Path(da)), _hardware_run(b_records, Path(db))]
        (a, _), (b, mb) = await _gather_pair(runs[0], runs[1], swap)
    return a, b, mb


async def _gather_pair(a: Awaitable[T], b: Awaitable[T], swap: bool) -> tuple[T, T]:
    if swap:
        rb, ra = await asyncio.gather(b, a)
    else:
        ra, rb = await asyncio.gather(a, b)
    return ra, rb


async def _sim_run(record: Path | None) -> tuple[float, float]:
    """(CPU s per robot s, robot s) of this process driving a route in auto for SIM_WALL_S wall
    seconds: the simulated robot (runtime, drivers and emulators) at time scale SCALE."""
    scenario = parse_scenario(SCENARIO_SPEC)
    robot = SimulatedRobot(
        SimulatedRobotOptions(
            scenario,
            time_scale=SCALE,
            listen_port=0,
            calibrated=True,
            record=RecordOptions(path=record) if record is not None else None,
        )
    )
    await robot.start()
    try:
        c = await MccClient.connect("127.0.0.1", robot.port)
        frame = LocalFrame.at(*scenario.origin)
        for x, y in scenario.waypoints:
            await c.add_waypoint(*frame.to_latlon(x, y))
        await c.set_mode(1)
        cpu0, t0 = proc_cpu_s(os.getpid()), robot.clock.now()
        await asyncio.sleep(SIM_WALL_S)
        cpu, robot_s = proc_cpu_s(os.getpid()) - cpu0, robot.clock.now() - t0
        await c.close()
    finally:
        await robot.stop()
    return cpu / robot_s, robot_s


async def _sim_process(record: Path | None) -> tuple[float, float]:
    """`_sim_run` in a process of its own (this module with --sim-run)."""
    args = [sys.executable, "-m", "bench.bench_recorder", "--sim-run"]
    if record is not None:
        args.append(str(record))
    proc = await asyncio.create_subprocess_exec(
        *args, stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.DEVNULL
    )
    out, _ = await asyncio.wait_for(proc.communicate(), SIM_WALL_S + 120)
    if proc.returncode != 0:
        raise RuntimeError(f"the simulated robot's run failed (exit {proc.returncode})")
    cost, robot_s = (float(v) for v in out.split())
    return cost, robot_s


async def _sim_pair(d: Path, i: int) -> tuple[float, float, float]:
    """Two simulated robots at once: (plain CPU s per robot s, recorded, MB per robot hour)."""
    path = d / f"sim{i}.mcap"
    (a, _), (b, robot_s) = await _gather_pair(_sim_process(None), _sim_process(path), i % 2 == 1)
    mb = path.stat().st_size / 1e6 / robot_s * 3600.0
    path.unlink()
    return a, b, mb


_GPS_LINE = (
    b"$PASHR,POS,0,12,120000.00,5700.0000,N,01000.0000,E,00050.00,,090.0,001.00,+000.00,"
    b"1.0,0.9,0.5,0.6,FW01*1F\r\n"
)
_COMPASS_LINE = b"$OHPR,090.0,0.5,0.2,22.1,0.1,0.2,0.3,0.4*3A\r\n"


def _cycle_us(record: bool, d: Path, n: int = 2000) -> float:
    """CPU µs per control cycle of the onboard chain fed one hardware-like cycle (a fix, a
    compass reading, odometry, and with the recorder also the UTC reading, two NMEA lines and
    five PURE telegrams), in a loop: the recorder's own cost, warm, without the machine's noise.
    The file's wall clock advances 50 ms a cycle, so chunks close at the robot's rate."""
    route = Route()
    route.add(0.0, 0.0)
    route.add(1000.0, 0.0)
    chain = OnboardChain(make_controller("default"), FusionEstimator(), route, ChainParams())
    rec = None
    wall = [0.0]
    if record:
        sink = McapSink(d / f"cycle{time.time_ns()}.mcap", wall=lambda: wall[0])
        rec = Recorder([sink], LocalFrame.at(57.0, 10.0))
        chain = RecordingChain.adopt(chain, rec)
        gps, compass = LineSplitter(rec, "gps"), LineSplitter(rec, "compass")
    chain.set_mode(MODE_AUTO)
    t0 = time.process_time()
    for i in range(n):
        t = i * 0.05
        wall[0] = t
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


def _ratio_rows(name: str, base: list[float], other: list[float]) -> list[object]:
    ratios = [o / b for b, o in zip(base, other, strict=True)]
    return [
        name,
        len(ratios),
        statistics.median(base),
        statistics.median(other),
        statistics.median(ratios),
        min(ratios),
        max(ratios),
    ]


_HEADER = ["pairs (run at the same time)", "n", "A median", "B median", "B/A median", "min", "max"]


def main() -> None:
    hw = [asyncio.run(_hardware_pair(False, True, i % 2 == 1)) for i in range(PAIRS)]
    aa = [asyncio.run(_hardware_pair(False, False, i % 2 == 1)) for i in range(AA_PAIRS)]
    print_table(
        f"altar robot --config (its own process, the emulators outside it) CPU s per robot s, "
        f"{HARDWARE_S:g} s driven by hand (goal: B/A ≤ 1.10)",
        _HEADER,
        [
            _ratio_rows(
                "A --no-record, B recording (the default)",
                [a for a, _, _ in hw],
                [b for _, b, _ in hw],
            ),
            _ratio_rows(
                "A/A: both --no-record (the method's noise)",
                [a for a, _, _ in aa],
                [b for _, b, _ in aa],
            ),
        ],
    )
    with tempfile.TemporaryDirectory() as d:
        sim = [asyncio.run(_sim_pair(Path(d), i)) for i in range(PAIRS)]
    print_table(
        f"simulated altar robot (runtime, drivers and emulators in one process) CPU s per robot s, "
        f"time scale {SCALE:g}, {SIM_WALL_S:g} s wall, driving a route (goal: B/A ≤ 1.10)",
        _HEADER,
        [
            _ratio_rows(
                "A not recording, B --record", [a for a, _, _ in sim], [b for _, b, _ in sim]
            )
        ],
    )
    with tempfile.TemporaryDirectory() as d:
        alone: list[float] = []
        recorded_us: list[float] = []
        for _ in range(PAIRS):  # interleaved
            alone.append(_cycle_us(False, Path(d)))
            recorded_us.append(_cycle_us(True, Path(d)))
    own = statistics.median(recorded_us) - statistics.median(alone)
    hw_base = statistics.median(a for a, _, _ in hw)
    share = own * 20 / 1e6 / hw_base  # 20 control cycles per robot second
    print_table(
        "the recorder's own CPU per control cycle (chain fed a hardware-like cycle in a loop, "
        "chunks closed every 10 cycles)",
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
    hw_mb = [mb for _, _, mb in hw]
    sim_mb = [mb for _, _, mb in sim]
    print_table(
        "recording size (zstd level 1 chunks closed every 0.5 s)",
        ["run", "min", "median", "max"],
        [
            ["altar robot --config, MB per hour", min(hw_mb), statistics.median(hw_mb), max(hw_mb)],
            [
                "simulated robot (with the true pose), MB per robot hour",
                min(sim_mb),
                statistics.median(sim_mb),
                max(sim_mb),
            ],
        ],
    )


if __name__ == "__main__":
    if sys.argv[1:2] == ["--sim-run"]:
        target = Path(sys.argv[2]) if len(sys.argv) > 2 else None
        print(*asyncio.run(_sim_run(target)))
    else:
        main()
