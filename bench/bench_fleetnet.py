"""`altar fleet run` over loopback (docs/fleet.md): the CPU of the supervisor as an MCC.

The robots are lightweight simulated ones: `altar.fake_robot.FakeRobot` (the contract's route
semantics, the RobuROC4 dynamics and a small line-following law in auto, at 2 m/s) behind one
`MccServer` each, all in this bench process, one protocol endpoint per robot on 127.0.0.1, plain
TCP. Each robot stands at the supervisor's default start on the Iowa parcel's second cell (12 m
implement, as the supervisor-step bench). `altar fleet run` is started as a process of its own
with one `--robot` per endpoint, runs WINDOW_S seconds of wall time after the supervisor has
started, and is then stopped with Ctrl-C (SIGINT: the operator's Abort, exit 1), printing its
figures (--json): supervisor steps, and the process CPU seconds (time.process_time) and wall
seconds from the supervisor's start to the end. The whole process's CPU (getrusage of the
child, from its start: imports, planning, building the supervisor) is shown too. The ratio is
CPU per wall second against the 1-robot run of the same command.
"""

from __future__ import annotations

import asyncio
import json
import math
import os
import resource
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

from altar.field.boundary import to_local
from altar.field.plan import PlanRequest, plan_field
from altar.fieldwork.files import read_field
from altar.fleet.supervisor import Supervisor
from altar.geo import heading_rad_to_compass_deg
from altar.vehicle.params import ROBUROC4
from bench.table import print_table

FIELDS = Path(__file__).resolve().parent.parent.parent / "shared" / "fields"
if not FIELDS.exists():
    FIELDS = Path("/work/shared/fields")
FIELD = ("us_iowa_two_cells.geojson", 2, 12.0)
TEAMS = (1, 20)
#: Wall seconds measured after the supervisor started.
WINDOW_S = 60.0
#: Wall seconds `altar fleet run` may take to plan and build its supervisor.
START_S = 120.0


class FakeTeam:
    """N fake robots behind N MCC servers, in an event loop of their own (a thread)."""

    def __init__(self, starts: list[tuple[float, float, float]]) -> None:
        self.starts = starts
        self.ports: list[int] = []
        self._ready = threading.Event()
        self._loop: asyncio.AbstractEventLoop | None = None
        self._stop: asyncio.Event | None = None
        self._thread = threading.Thread(target=self._run, daemon=True)

    def __enter__(self) -> FakeTeam:
        self._thread.start()
        if not self._ready.wait(60.0):
            raise RuntimeError("the fake robots did not start")
        return self

    def __exit__(self, *exc: object) -> None:
        if self._loop is not None and self._stop is not None:
            self._loop.call_soon_threadsafe(self._stop.set)
        self._thread.join(30.0)

    def _run(self) -> None:
        asyncio.run(self._serve())

    async def _serve(self) -> None:
        from altar.fake_robot import FakeRobot, FakeRobotParams
        from altar.server import MccServer

        self._loop = asyncio.get_running_loop()
        self._stop = asyncio.Event()
        servers = []
        for lat, lon, heading_deg in self.starts:
            p = FakeRobotParams(
                start_lat_deg=lat,
                start_lon_deg=lon,
                start_heading_deg=heading_deg,
                auto_speed_mps=2.0,
            )
            s = MccServer(FakeRobot(p), "127.0.0.1", 0)
            await s.start()
            servers.append(s)
            self.ports.append(s.port)
        self._ready.set()
        try:
            await self._stop.wait()
        finally:
            for s in servers:
                await s.close()


def _starts(n: int) -> list[tuple[float, float, float]]:
    name, part, width = FIELD
    local = to_local(read_field(FIELDS / name), part)
    plan = plan_field(local.polygon, PlanRequest(width), ROBUROC4)
    sup = Supervisor(plan, [f"r{k + 1}" for k in range(n)], ROBUROC4)
    out = []
    for k in range(n):
        x, y = sup.default_start(k)
        lat, lon = local.frame.to_latlon(x, y)
        out.append((lat, lon, heading_rad_to_compass_deg(sup.default_heading(k))))
    return out


def _children_cpu_s() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def measure(n: int) -> dict[str, Any]:
    name, part, width = FIELD
    with FakeTeam(_starts(n)) as team:
        argv = [
            sys.executable,
            "-m",
            "altar",
            "fleet",
            "run",
            "--field",
            str(FIELDS / name),
            "--part",
            str(part),
            "--width",
            str(width),
            "--json",
            "--progress-every",
            "1000",
            *(f"--robot=r{k + 1}=127.0.0.1:{port}" for k, port in enumerate(team.ports)),
        ]
        cpu0 = _children_cpu_s()
        proc = subprocess.Popen(
            argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True
        )
        assert proc.stderr is not None
        t0 = time.monotonic()
        try:
            # The supervisor has started once it says it is driving.
            while time.monotonic() - t0 < START_S:
                line = proc.stderr.readline()
                if not line or "driving" in line:
                    break
            time.sleep(WINDOW_S)
            os.killpg(proc.pid, signal.SIGINT)
            out, err = proc.communicate(timeout=60.0)
        finally:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
        total_cpu = _children_cpu_s() - cpu0
    lines = [ln for ln in out.splitlines() if ln.startswith("{")]
    if not lines:
        raise RuntimeError(f"altar fleet run printed no figures: {err[-2000:]}")
    fig: dict[str, Any] = json.loads(lines[-1])
    fig["process_cpu_s"] = total_cpu
    return fig


def main() -> None:
    rows = []
    base: float | None = None
    for n in TEAMS:
        f = measure(n)
        per_wall = f["cpu_s"] / f["wall_s"] if f["wall_s"] > 0 else math.nan
        per_step = 1e3 * f["cpu_s"] / f["steps"] if f["steps"] else math.nan
        if n == TEAMS[0]:
            base = per_wall
        rows.append(
            (
                n,
                f["steps"],
                f["commands"],
                f["wall_s"],
                f["cpu_s"],
                per_wall,
                per_step,
                per_wall / base if base else math.nan,
                f["process_cpu_s"],
            )
        )
    name, part, width = FIELD
    print_table(
        f"altar fleet run CPU over loopback ({name} part {part} at {width:g} m; FakeRobot "
        f"endpoints in one process, plain TCP, Pose + Guidance at 5 Hz each; {WINDOW_S:g} s of "
        "wall time after the supervisor's start)",
        (
            "robots",
            "steps",
            "commands",
            "wall s",
            "CPU s",
            "CPU s per wall s",
            "CPU ms per step",
            "ratio to 1 robot",
            "process CPU s (from its start)",
        ),
        rows,
    )


if __name__ == "__main__":
    main()
