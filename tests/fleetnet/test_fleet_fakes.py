"""`altar fleet run`'s network shell against in-memory robots (FakeRobot behind MccServer, in a
thread of their own, time-scaled so a field takes seconds): a robot whose connection goes is down
and the others finish its work; Ctrl-C aborts every robot; a robot in auto is refused without
--force."""

from __future__ import annotations

import asyncio
import contextlib
import io
import json
import os
import signal
import threading
import time
from collections.abc import Callable
from pathlib import Path

from altar.cli import main
from altar.fake_robot import FakeRobot, FakeRobotParams
from altar.field.plan import PlanRequest, plan_field
from altar.fieldwork.files import load_local_field
from altar.fleet.supervisor import Supervisor
from altar.geo import heading_rad_to_compass_deg
from altar.protocol import Mode
from altar.server import MccServer
from altar.vehicle.params import ROBUROC4

FIELD = Path(__file__).parent / "data" / "field_36x30.geojson"
#: Robot seconds per wall second: the field's minute in a few seconds.
SCALE = 10.0
#: When r2's link goes, wall seconds after the start of driving (20 robot-seconds: 1.5 to 3 s
#: finish; at 1 s the core itself stalls, docs/fleet.md "Liveness after a failure").
AFTER_S = 2.0


class Team:
    """FakeRobots at the supervisor's default starts, one MccServer each, in their own loop."""

    def __init__(self, n: int) -> None:
        local = load_local_field(FIELD)
        plan = plan_field(local.polygon, PlanRequest(width_m=6.0, angle_deg=90.0), ROBUROC4)
        sup = Supervisor(plan, [f"r{k + 1}" for k in range(n)], ROBUROC4)
        self.params = []
        for k in range(n):
            lat, lon = local.frame.to_latlon(*sup.default_start(k))
            heading = heading_rad_to_compass_deg(sup.default_heading(k))
            self.params.append(FakeRobotParams(lat, lon, heading, auto_speed_mps=2.0))
        self.robots: list[FakeRobot] = []
        self.servers: list[MccServer] = []
        self.ports: list[int] = []
        self.loop: asyncio.AbstractEventLoop | None = None
        self._ready = threading.Event()
        self._stop: asyncio.Event | None = None
        self._thread = threading.Thread(target=lambda: asyncio.run(self._serve()), daemon=True)

    def __enter__(self) -> Team:
        self._thread.start()
        assert self._ready.wait(30.0)
        return self

    def __exit__(self, *exc: object) -> None:
        assert self.loop is not None and self._stop is not None
        self.loop.call_soon_threadsafe(self._stop.set)
        self._thread.join(30.0)

    def call(self, fn: Callable[[], object]) -> None:
        """Run fn in the robots' loop (a coroutine function is awaited there)."""
        assert self.loop is not None

        async def run() -> None:
            r = fn()
            if asyncio.iscoroutine(r):
                await r

        asyncio.run_coroutine_threadsafe(run(), self.loop).result(10.0)

    async def _serve(self) -> None:
        self.loop = asyncio.get_running_loop()
        self._stop = asyncio.Event()
        t0 = time.monotonic()

        def clock() -> float:
            return (time.monotonic() - t0) * SCALE

        for p in self.params:
            robot = FakeRobot(p, clock=clock)
            server = MccServer(robot, "127.0.0.1", 0, clock=clock, time_scale=SCALE)
            await server.start()
            self.robots.append(robot)
            self.servers.append(server)
            self.ports.append(server.port)
        self._ready.set()
        await self._stop.wait()
        for s in self.servers:
            await s.close()


def _fleet_run(
    team: Team, *extra: str, driving: Callable[[], None] | None = None, after_s: float = 1.0
) -> tuple[int, dict[str, object] | None, str]:
    """`altar fleet run` in this process; `driving` is called (from a thread) `after_s` after it
    says it is driving (so a SIGINT never lands before its handler is in place)."""
    argv = ["fleet", "run", "--field", str(FIELD), "--width", "6", "--angle", "90", "--json"]
    argv += [f"--robot=r{k + 1}=127.0.0.1:{p}" for k, p in enumerate(team.ports)]
    out, err = io.StringIO(), io.StringIO()
    done = threading.Event()

    def watch() -> None:
        while not done.wait(0.05):
            if "driving" in err.getvalue():
                if not done.wait(after_s) and driving is not None:
                    driving()
                return

    watcher = threading.Thread(target=watch, daemon=True)
    watcher.start()
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            rc = main([*argv, *extra])
    finally:
        done.set()
        watcher.join(5.0)
    text = out.getvalue().strip()
    return rc, json.loads(text) if text else None, err.getvalue()


def _ctrl_c() -> None:
    os.kill(os.getpid(), signal.SIGINT)


def test_a_robot_whose_link_goes_is_down_and_the_others_finish_the_field() -> None:
    with Team(3) as team:
        # r2's server goes (its connections close) some robot-seconds into the headland.
        rc, report, err = _fleet_run(
            team,
            "--stall-timeout",
            "30",
            driving=lambda: team.call(team.servers[1].close),
            after_s=AFTER_S,
        )
    assert rc == 0 and report is not None, err[-3000:]
    per = {p["name"]: p for p in report["per_robot"]}  # type: ignore[union-attr]
    assert per["r2"]["down"].startswith("link lost")
    assert per["r1"]["finished"] and per["r3"]["finished"]
    assert report["rows_done"] == report["rows"]
    assert "r2 down" in str(report["message"])


def test_ctrl_c_aborts_every_robot_and_exits_1() -> None:
    with Team(2) as team:
        rc, report, err = _fleet_run(team, driving=_ctrl_c)
        modes = [r.mode() for r in team.robots]
    assert rc == 1 and report is not None, err[-3000:]
    assert "operator abort" in str(report["message"])
    assert modes == [Mode.MANUAL, Mode.MANUAL]


def test_a_robot_in_auto_is_refused_without_force() -> None:
    with Team(2) as team:
        team.call(lambda: team.robots[1].set_mode(Mode.AUTO))
        rc, report, err = _fleet_run(team)
        assert rc == 1 and report is None
        assert (
            err.strip().splitlines()[-1]
            == "altar fleet run: r2 is in auto; --force sets manual first"
        )
        # With --force: manual first, then driven (until Ctrl-C, to keep the test short).
        rc, report, err = _fleet_run(team, "--force", driving=_ctrl_c)
    assert rc == 1 and report is not None, err[-3000:]
    assert all(p["waypoints"] > 0 and p["down"] is None for p in report["per_robot"])  # type: ignore[union-attr]
