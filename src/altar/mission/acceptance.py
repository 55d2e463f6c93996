"""The appendix B acceptance test, automated: a scripted MCC drives simulated robots over TCP.

A mission client: for each controller, each test starts `altar robot` (simulated, time-scaled) in
a child process on a scenario's world, logging its TRUE trajectory; the MCC (the client library)
performs the journal's steps; table 8.1 is printed from the logs with the metrics of
simulation.md, one status column per controller, and worksheet 8's figures go to OUT/CONTROLLER/.
Every child process is ended on every exit path.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
import os
import signal
import socket
import sys
import time
import tomllib
from collections.abc import AsyncIterator, Awaitable, Callable, Mapping
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from altar.client import MccClient
from altar.estimation.select import estimator_for_controller
from altar.geo import LocalFrame, compass_deg_to_heading_rad, wrap_angle
from altar.mission.override import apply_override, read_override
from altar.mission.records import SUBSCRIPTIONS, MccView, TestRecord
from altar.mission.table81 import evaluate, format_table, requirements
from altar.protocol import (
    AimStatus,
    BatteryStatus,
    DifferentialStatus,
    GpsStatus,
    GuidanceFlag,
    GuidanceStatus,
    PoseStatus,
)
from altar.sim.scenario import Scenario
from altar.study.tomlfile import dumps

ARRIVE_M = 0.3
CALIBRATION_SPEED_MPS = 2.3
#: The controllers `altar acceptance` compares by default: the worksheets' law and the project's.
DEFAULT_CONTROLLERS = ("helmsman", "default")
#: (test name, scenario) of appendix B.
TESTS = (("test1", "acceptance-test1"), ("test2", "acceptance-test2"))


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def builtin_document(name: str) -> dict[str, Any]:
    """A packaged scenario (altar/sim/scenarios/NAME.toml) as its TOML document."""
    ref = resources.files("altar.sim").joinpath("scenarios", f"{name}.toml")
    return tomllib.loads(ref.read_text(encoding="utf-8"))


@dataclass(frozen=True, slots=True)
class World:
    """One test's world: the scenario (overrides merged) and its TOML text, for `altar robot`."""

    name: str
    scenario: Scenario
    text: str


def worlds(override: Path | None = None) -> dict[str, World]:
    """The two tests' worlds with `override` merged in (raises OverrideError / ScenarioError
    naming the file and key; nothing has started then)."""
    extra = read_override(override) if override is not None else {}
    out = {}
    for test, name in TESTS:
        source = f"--override {override} (into {name})" if override else f"<builtin {name}>"
        doc, scenario = apply_override(builtin_document(name), extra, source)
        out[test] = World(name, scenario, dumps(doc))
    return out


class RobotProcess:
    """`altar robot` in a child process (its own process group, so nothing outlives us)."""

    def __init__(self, args: list[str]) -> None:
        self.args = args
        self.proc: asyncio.subprocess.Process | None = None
        self.port = 0

    async def start(self, timeout_s: float = 30.0) -> int:
        self.port = _free_port()
        self.proc = await asyncio.create_subprocess_exec(
            sys.executable,
            "-m",
            "altar.cli",
            "robot",
            *self.args,
            "--listen",
            f"127.0.0.1:{self.port}",
            stdout=asyncio.subprocess.PIPE,
            start_new_session=True,
        )
        assert self.proc.stdout is not None
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            line = await asyncio.wait_for(self.proc.stdout.readline(), deadline - time.monotonic())
            if not line:
                raise RuntimeError(f"altar robot exited (code {await self.proc.wait()})")
            if b"MCC port open" in line:
                return self.port
        raise TimeoutError("altar robot did not open its MCC port in time")

    async def stop(self) -> None:
        p = self.proc
        if p is None or p.returncode is not None:
            return
        with contextlib.suppress(ProcessLookupError):
            os.killpg(p.pid, signal.SIGTERM)
        try:
            await asyncio.wait_for(p.wait(), 10.0)
        except TimeoutError:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(p.pid, signal.SIGKILL)
            await p.wait()


@contextlib.asynccontextmanager
async def robot_process(args: list[str]) -> AsyncIterator[RobotProcess]:
    rp = RobotProcess(args)
    try:
        await rp.start()
        yield rp
    finally:
        await rp.stop()


async def _watch(client: MccClient, view: MccView) -> None:
    names = {
        GpsStatus: "gps",
        BatteryStatus: "battery",
        DifferentialStatus: "differential",
        PoseStatus: "pose",
        GuidanceStatus: "guidance",
        AimStatus: "aim",
    }
    async for item in client.statuses():
        s = item.status
        name = names.get(type(s), type(s).__name__)
        view.counts[name] += 1
        view.first_wall.setdefault(name, item.t_unix_s)
        view.last_wall[name] = item.t_unix_s
        if isinstance(s, PoseStatus):
            view.pose = s
        elif isinstance(s, GuidanceStatus):
            view.guidance = s
        elif isinstance(s, AimStatus):
            view.on_aim(item.t_unix_s, s)


class Mcc:
    """The dummy MCC of appendix B, scripted."""

    def __init__(self, client: MccClient, view: MccView, frame: LocalFrame, time_scale: float):
        self.client = client
        self.view = view
        self.frame = frame
        self.time_scale = time_scale
        # Commands at 10 Hz of ROBOT time (and never below the dead-man's 10 Hz of wall time).
        self.command_wall_s = min(0.1, 0.1 / time_scale)

    def position(self) -> tuple[float, float, float, float]:
        """Local x, y (m), heading (rad CCW from east) and speed from the latest Pose."""
        p = self.view.pose
        if p is None:
            raise RuntimeError("no Pose status yet")
        x, y = self.frame.to_local(p.lat_deg, p.lon_deg)
        return x, y, compass_deg_to_heading_rad(p.heading_deg), p.speed_mps

    async def wait_for(self, cond: object, timeout_robot_s: float, what: str) -> None:
        deadline = time.monotonic() + timeout_robot_s / self.time_scale
        while not cond():  # type: ignore[operator]
            if time.monotonic() > deadline:
                raise TimeoutError(f"timed out waiting for {what}")
            await asyncio.sleep(0.01)

    async def stop_vehicle(self) -> None:
        t_end = time.monotonic() + 30.0 / self.time_scale
        while time.monotonic() < t_end:
            await self.client.drive(0.0, 0.0)
            await asyncio.sleep(self.command_wall_s)
            if self.view.pose is not None and abs(self.view.pose.speed_mps) < 0.02:
                break

    async def calibrate(self) -> None:
        """Mode 3, straight ahead above 2 m/s until Guidance says calibrated (bit0)."""
        await self.client.set_mode(3)

        def calibrated() -> bool:
            g = self.view.guidance
            return g is not None and bool(g.flags & GuidanceFlag.HEADING_CALIBRATED)

        deadline = time.monotonic() + 30.0 / self.time_scale
        while not calibrated():
            if time.monotonic() > deadline:
                raise TimeoutError("calibration did not finish within 30 s of driving")
            await self.client.drive(CALIBRATION_SPEED_MPS, 0.0)
            await asyncio.sleep(self.command_wall_s)
        await self.stop_vehicle()

    async def drive_to(self, target: tuple[float, float], timeout_robot_s: float = 90.0) -> None:
        """A simple steering law: turn towards the target, slow down near it, stop within 0.3 m."""
        deadline = time.monotonic() + timeout_robot_s / self.time_scale
        while True:
            if time.monotonic() > deadline:
                raise TimeoutError(f"could not reach {target} by manual driving")
            x, y, h, _ = self.position()
            dx, dy = target[0] - x, target[1] - y
            dist = math.hypot(dx, dy)
            if dist < ARRIVE_M * 0.5:
                break
            err = wrap_angle(math.atan2(dy, dx) - h)
            if abs(err) > 0.6:
                v, w = 0.45, math.copysign(0.7, err)  # the limiter allows (0.45 − 0.2)/0.34
            else:
                v = max(0.25, min(1.2, 0.6 * dist))
                w = max(-2.0, min(2.0, 2.0 * err))
            await self.client.drive(v, w)
            await asyncio.sleep(self.command_wall_s)
        await self.stop_vehicle()

    async def send_route(self, record: TestRecord, points: list[tuple[float, float]]) -> None:
        for lat, lon in points:
            await self.client.add_waypoint(lat, lon)
        record.waypoints_sent = list(points)
        back = await self.client.get_waypoints()
        record.waypoints_read_back = list(back.points)

    async def run_route(self, timeout_robot_s: float) -> None:
        await self.client.set_mode(1)

        def active() -> bool:
            g = self.view.guidance
            return g is not None and g.mode == 1 and bool(g.flags & GuidanceFlag.ROUTE_ACTIVE)

        await self.wait_for(active, 10.0, "the route to start")

        def done() -> bool:
            g = self.view.guidance
            p = self.view.pose
            return (
                g is not None
                and not (g.flags & GuidanceFlag.ROUTE_ACTIVE)
                and p is not None
                and abs(p.speed_mps) < 0.01
            )

        await self.wait_for(done, timeout_robot_s, "the end of the route")
        # Stand still a second so the log holds the final standstill (r.2), then clear.
        await asyncio.sleep(1.0 / self.time_scale)

    async def clear(self, record: TestRecord) -> None:
        await self.client.clear_waypoints()
        back = await self.client.get_waypoints()
        record.read_back_after_clear = len(back.points)


async def _session(
    port: int, record: TestRecord, time_scale: float
) -> tuple[MccClient, Mcc, asyncio.Task[None]]:
    client = await MccClient.connect("127.0.0.1", port)
    for sensor, hz in SUBSCRIPTIONS.items():
        await client.subscribe(sensor, hz=hz)
    frame = LocalFrame.at(*record.scenario.origin)
    watcher = asyncio.create_task(_watch(client, record.view))
    mcc = Mcc(client, record.view, frame, time_scale)
    await mcc.wait_for(lambda: record.view.pose is not None, 10.0, "the first Pose status")
    return client, mcc, watcher


TestBody = Callable[[Mcc, TestRecord], Awaitable[None]]


async def run_test(
    name: str,
    world: World,
    out: Path,
    time_scale: float,
    calibration: Path,
    body: TestBody,
    controller: str,
) -> TestRecord:
    """One test: a simulated robot on the world, logging to out/NAME.csv, and an MCC session
    running `body`; the robot process ends whatever happens."""
    path = out / f"{name}.toml"  # the world as run, overrides merged: replayable
    path.write_text(world.text, encoding="utf-8")
    record = TestRecord(name.replace("test", "test "), world.scenario, controller)
    estimator = world.scenario.robot.estimator or estimator_for_controller(controller)
    record.antenna_steered = estimator == "passthrough"
    # The worksheets' helmsman swings more than 1 m past the line after its turns (at the
    # antenna it steers by): the runtime's cross-track abort would stop test 1 midway, so
    # the reproduction turns it off (see docs/runtime.md).
    args = ["--scenario", str(path), "--time-scale", str(time_scale), "--max-xte-abort", "0"]
    args += ["--log", str(out / f"{name}.csv"), "--calibration", str(calibration)]
    args += ["--controller", controller]
    t0 = time.monotonic()
    async with robot_process(args) as rp:
        client, mcc, watcher = await _session(rp.port, record, time_scale)
        try:
            await body(mcc, record)
        finally:
            watcher.cancel()
            await client.close()
    record.wall_s = time.monotonic() - t0
    return record


async def _test1_body(mcc: Mcc, record: TestRecord) -> None:
    """Calibrate, drive to the five positions and log them, return, send them, auto, clear."""
    await mcc.calibrate()
    await mcc.client.set_mode(2)
    logged: list[tuple[float, float]] = []
    for target in record.scenario.waypoints:
        await mcc.drive_to(target)
        assert record.view.pose is not None
        logged.append((record.view.pose.lat_deg, record.view.pose.lon_deg))
    await mcc.drive_to(mcc.frame.to_local(*logged[0]))
    await mcc.send_route(record, logged)
    await mcc.run_route(240.0)
    await mcc.clear(record)


async def _test2_body(mcc: Mcc, record: TestRecord) -> None:
    """A fresh robot facing away from the end point: its two waypoints, auto, clear."""
    points = [mcc.frame.to_latlon(x, y) for x, y in record.scenario.waypoints]
    await mcc.send_route(record, points)
    await mcc.run_route(120.0)
    await mcc.clear(record)


BODIES: dict[str, TestBody] = {"test1": _test1_body, "test2": _test2_body}


async def run_controller(
    controller: str, tests: Mapping[str, World], out: Path, time_scale: float
) -> tuple[TestRecord, TestRecord]:
    """Appendix B for one controller: test 1 calibrates afresh (mode 3), test 2 loads its
    calibration file; logs, figures and the worlds as run go to `out`."""
    out.mkdir(parents=True, exist_ok=True)
    calibration = out / "calibration.toml"
    calibration.unlink(missing_ok=True)
    records = []
    for test in ("test1", "test2"):
        r = await run_test(
            test, tests[test], out, time_scale, calibration, BODIES[test], controller
        )
        print(f"  {controller}: {r.name} ran in {r.wall_s:.1f} s wall", file=sys.stderr, flush=True)
        records.append(r)
    for r, test in zip(records, ("test1", "test2"), strict=True):
        evaluate(r, out / f"{test}.csv", out / test)
    return records[0], records[1]


async def run_acceptance(
    out: Path,
    time_scale: float,
    controllers: tuple[str, ...] = DEFAULT_CONTROLLERS,
    tests: Mapping[str, World] | None = None,
) -> int:
    """Appendix B for each controller in turn, then table 8.1 side by side."""
    tests = worlds() if tests is None else tests
    t0 = time.monotonic()
    print(
        f"Acceptance test (appendix B) on simulated robots at {time_scale:g}× real time, "
        f"{' and '.join(controllers)} …",
        file=sys.stderr,
        flush=True,
    )
    results = {c: await run_controller(c, tests, out / c, time_scale) for c in controllers}
    print(file=sys.stderr, flush=True)
    print(format_table({c: requirements(r1, r2, time_scale) for c, (r1, r2) in results.items()}))
    for c, pair in results.items():
        for r in pair:
            for note in r.notes:
                print(f"note ({c}, {r.name}): {note}")
    where = ", ".join(f"{out / c}/" for c in controllers)
    print(
        f"\nTrue trajectories, figures 8.1–8.8, the worlds as run and the calibration files are in "
        f"{where} (whole run {time.monotonic() - t0:.1f} s wall)."
    )
    return 0
