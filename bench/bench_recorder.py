"""The flight recorder's cost: CPU seconds per robot second of `altar robot` with and without
recording (same scenario, same time scale, one process), and the recording's MB per hour."""

from __future__ import annotations

import asyncio
import statistics
import tempfile
import time
from pathlib import Path

from altar.client import MccClient
from altar.geo import LocalFrame
from altar.recorder.robot import RecordOptions
from altar.runtime.simulated import SimulatedRobot, SimulatedRobotOptions
from altar.sim.scenario import parse_scenario
from bench.table import print_table

SCALE = 5.0
WALL_S = 6.0
REPEATS = 3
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
    base = statistics.median(plain)
    rows = [
        ["without recording (baseline)", min(plain), base, max(plain), 1.0],
        [
            "with --record",
            min(recorded),
            statistics.median(recorded),
            max(recorded),
            statistics.median(recorded) / base,
        ],
    ]
    print_table(
        f"altar robot CPU s per robot s (time scale {SCALE:g}, {WALL_S:g} s wall each, "
        "goal: ratio ≤ 1.10)",
        ["run", "min", "median", "max", "ratio"],
        rows,
    )
    print_table(
        "recording size (zstd chunks closed every 0.5 s)",
        ["run", "min", "median", "max"],
        [["MB per robot hour", min(mb_per_h), statistics.median(mb_per_h), max(mb_per_h)]],
    )


if __name__ == "__main__":
    main()
