"""The soak: the simulated `altar robot` for hours under a full MCC load, watched for leaks.

The robot (`SimulatedRobot`: the runtime, the real drivers, the byte-level emulators on ptys and
loopback UDP) runs in this process so its event loop, memory and descriptors can be read; the MCC
clients (`altar.mission.soak_clients`) run in a child process. The world's scenario schedules
periodic faults with the existing keys: GPS outages the estimator bridges (1 s), a compass outage
it bridges (0.3 s), and every other period a GPS outage that stops the robot (3 s, 0x03 + 0x08;
the commanding client sets auto again).

Measured (docs/soak.md): resident memory after the warm-up and at the end, every control cycle's
lateness and latency (wall: its start against its schedule, and until its command is out),
overruns, and the asyncio tasks, file descriptors and sockets
before the clients connect and after they have gone.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import os
import resource
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from altar.runtime.simulated import SimulatedRobot, SimulatedRobotOptions
from altar.sim.scenario import DEFAULT_ORIGIN, Scenario, parse_scenario

PAGE_BYTES = resource.getpagesize()


@dataclass(frozen=True, slots=True)
class SoakOptions:
    robot_s: float = 7200.0
    time_scale: float = 5.0
    clients: int = 10
    hz: float = 20.0
    #: Robot seconds between fault rounds (bridged GPS and compass outages; every other round
    #: also a GPS outage that stops the robot).
    fault_period_s: float = 600.0
    #: Fraction of the run before memory is taken as the reference.
    warmup_fraction: float = 0.2
    sample_wall_s: float = 5.0
    reconnect_s: float = 30.0


@dataclass(frozen=True, slots=True)
class Resources:
    tasks: int
    fds: int
    sockets: int
    rss_bytes: int


@dataclass(slots=True)
class SoakReport:
    options: SoakOptions
    robot_s: float = 0.0
    wall_s: float = 0.0
    cycles: int = 0
    overruns: int = 0
    #: Percentiles (wall ms) after the warm-up, p50, p99, p99.9, max: a cycle's start against
    #: its schedule, and its latency (from the scheduled start until the command is out).
    lateness_ms: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    latency_ms: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    before: Resources | None = None
    after_warmup: Resources | None = None
    peak: Resources | None = None
    end: Resources | None = None
    after: Resources | None = None
    clients: dict[str, object] = field(default_factory=dict)
    faults: int = 0

    @property
    def memory_growth(self) -> float:
        """Resident memory growth from the end of the warm-up to the end (fraction)."""
        if self.after_warmup is None or self.end is None:
            return float("nan")
        return self.end.rss_bytes / self.after_warmup.rss_bytes - 1.0

    @property
    def leaked(self) -> dict[str, int]:
        """Tasks, fds and sockets left over once the clients are gone (0 each: no leak)."""
        b, a = self.before, self.after
        if b is None or a is None:
            return {}
        return {"tasks": a.tasks - b.tasks, "fds": a.fds - b.fds, "sockets": a.sockets - b.sockets}


async def resources() -> Resources:
    """Tasks, fds, sockets and RSS now. Tasks: the fewest over a few looks 5 ms apart, since the
    control loop's sleep (`wait_for`) is a task only while it waits."""
    tasks = len(asyncio.all_tasks())
    for _ in range(5):
        await asyncio.sleep(0.005)
        tasks = min(tasks, len(asyncio.all_tasks()))
    fds = os.listdir("/proc/self/fd")
    sockets = 0
    for fd in fds:
        with contextlib.suppress(OSError):
            if os.readlink(f"/proc/self/fd/{fd}").startswith("socket:"):
                sockets += 1
    with open("/proc/self/statm", encoding="ascii") as f:
        rss = int(f.read().split()[1]) * PAGE_BYTES
    return Resources(tasks, len(fds), sockets, rss)


def soak_route() -> list[tuple[float, float]]:
    """Rows 20 m long, 3 m apart (local metres): about a minute of driving per loop."""
    pts: list[tuple[float, float]] = []
    for r in range(4):
        xs = (0.0, 20.0) if r % 2 == 0 else (20.0, 0.0)
        pts.extend((x, 3.0 * r) for x in xs)
    return pts


def soak_scenario(options: SoakOptions) -> Scenario:
    p = options.fault_period_s
    gps: list[list[float]] = []
    mag: list[list[float]] = []
    k = 0
    while k * p < options.robot_s + p:
        t = k * p
        gps.append([t + 0.3 * p, t + 0.3 * p + 1.0])  # bridged
        mag.append([t + 0.6 * p, t + 0.6 * p + 0.3])  # bridged
        if k % 2 == 1:
            gps.append([t + 0.9 * p, t + 0.9 * p + 3.0])  # GPS lost: a stop
        k += 1
    return parse_scenario(
        {
            "name": "soak",
            "origin": {"lat": DEFAULT_ORIGIN[0], "lon": DEFAULT_ORIGIN[1]},
            "waypoints": [list(q) for q in soak_route()],
            "start": {"x": 0.0, "y": 0.0, "heading_deg": 0.0},
            "sensors": {"gps_outages": gps, "mag_outages": mag},
        },
        "<soak>",
    )


def _percentiles(values: np.ndarray) -> tuple[float, float, float, float]:
    if values.size == 0:
        return (0.0, 0.0, 0.0, 0.0)
    p = np.percentile(values, [50.0, 99.0, 99.9]) * 1000.0
    return (float(p[0]), float(p[1]), float(p[2]), float(values.max() * 1000.0))


async def run_soak(
    options: SoakOptions, progress: Callable[[str], None] | None = None
) -> SoakReport:
    report = SoakReport(options)
    scenario = soak_scenario(options)
    report.faults = len(scenario.sensors.gps_outages) + len(scenario.sensors.mag_outages)
    robot = SimulatedRobot(
        SimulatedRobotOptions(
            scenario=scenario, time_scale=options.time_scale, listen_port=0, calibrated=True
        )
    )
    # Every cycle's lateness and run time, in arrays allocated and written before the warm-up
    # (np.zeros maps its pages lazily: they would be counted as growth as they fill).
    capacity = int(options.robot_s / 0.05 * 1.2) + 1000
    lateness = np.full(capacity, np.nan)
    run_time = np.full(capacity, np.nan)
    n = 0
    warm_cycle = 0

    def observe(late_s: float, ran_s: float) -> None:
        nonlocal n
        if n < capacity:
            lateness[n] = late_s
            run_time[n] = ran_s
            n += 1

    await robot.start()
    try:
        robot.runtime.cycle_observer = observe
        report.before = await resources()
        route = [robot.world.frame.to_latlon(x, y) for x, y in soak_route()]
        clients = await asyncio.create_subprocess_exec(
            sys.executable,
            "-m",
            "altar.mission.soak_clients",
            "--port",
            str(robot.port),
            "--clients",
            str(options.clients),
            "--hz",
            str(options.hz),
            "--reconnect-s",
            str(options.reconnect_s),
            "--route",
            json.dumps(route),
            stdin=asyncio.subprocess.PIPE,
            stdout=asyncio.subprocess.PIPE,
        )
        t0 = time.monotonic()
        warmup_s = options.robot_s * options.warmup_fraction
        peak = report.before
        end = report.before
        while robot.clock.now() < options.robot_s:
            await asyncio.sleep(options.sample_wall_s)
            if clients.returncode is not None:
                raise RuntimeError(f"the MCC clients exited ({clients.returncode})")
            end = await resources()
            if report.after_warmup is None and robot.clock.now() >= warmup_s:
                report.after_warmup = end
                warm_cycle = n
            peak = Resources(
                *(max(a, b) for a, b in zip(_astuple(peak), _astuple(end), strict=True))
            )
            if progress is not None:
                progress(
                    f"robot {robot.clock.now():7.0f} s / {options.robot_s:.0f} s, "
                    f"{end.rss_bytes / 1e6:6.1f} MB, {end.tasks} tasks, {end.fds} fds, "
                    f"{robot.runtime.controller.overruns} overruns"
                )
        report.end = end
        report.peak = peak
        report.wall_s = time.monotonic() - t0
        report.robot_s = robot.clock.now()
        assert clients.stdin is not None
        clients.stdin.close()
        out, _ = await asyncio.wait_for(clients.communicate(), 30)
        lines = out.decode().strip().splitlines()
        report.clients = json.loads(lines[-1]) if lines else {}
        server = robot.runtime.server
        deadline = time.monotonic() + 10
        while server is not None and server.client_count and time.monotonic() < deadline:
            await asyncio.sleep(0.1)
        await asyncio.sleep(1.0)  # let closed transports finish
        report.after = await resources()
        c = robot.runtime.controller
        report.cycles, report.overruns = c.cycles, c.overruns
    finally:
        robot.runtime.cycle_observer = None
        await robot.stop()
    late = np.maximum(lateness[warm_cycle:n], 0.0)
    report.lateness_ms = _percentiles(late)
    report.latency_ms = _percentiles(late + run_time[warm_cycle:n])
    return report


def _astuple(r: Resources) -> tuple[int, int, int, int]:
    return (r.tasks, r.fds, r.sockets, r.rss_bytes)
