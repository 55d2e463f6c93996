"""The appendix B acceptance test, automated: a scripted MCC drives simulated robots over TCP.

Each test starts `altar robot` (simulated, time-scaled) in a child process on a scenario's world,
logging its TRUE trajectory; the MCC (the client library) performs the journal's steps; table 8.1
is printed from the logs with the metrics of simulation.md, and worksheet 8's figures go to out/.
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
from collections import Counter
from collections.abc import AsyncIterator, Awaitable, Callable
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from altar.client import MccClient
from altar.estimation.select import estimator_for_controller
from altar.geo import LocalFrame, compass_deg_to_heading_rad, wrap_angle
from altar.protocol import (
    AimStatus,
    BatteryStatus,
    DifferentialStatus,
    GpsStatus,
    GuidanceFlag,
    GuidanceStatus,
    PoseStatus,
    SensorId,
)
from altar.sim.metrics import score
from altar.sim.run import AimSample, SimResult
from altar.sim.scenario import Scenario, load_scenario
from altar.sim.trajectory import Trajectory

#: Subscriptions held throughout (Hz of robot time): the journal's GPS at 10 Hz, Battery and
#: Differential (internal sensors, c.2), and Pose/Guidance/Aim for steering and figure 8.1.
SUBSCRIPTIONS: dict[SensorId, float] = {
    SensorId.GPS: 10.0,
    SensorId.BATTERY: 1.0,
    SensorId.DIFFERENTIAL: 10.0,
    SensorId.POSE: 20.0,
    SensorId.GUIDANCE: 10.0,
    SensorId.AIM: 10.0,
}
ARRIVE_M = 0.3
CALIBRATION_SPEED_MPS = 2.3


@dataclass(slots=True)
class MccView:
    """What the scripted MCC knows: the latest statuses, counted per sensor."""

    pose: PoseStatus | None = None
    guidance: GuidanceStatus | None = None
    counts: Counter[str] = field(default_factory=Counter)
    aims: list[tuple[float, float, float]] = field(default_factory=list)  # wall t, lat, lon
    first_wall: dict[str, float] = field(default_factory=dict)
    last_wall: dict[str, float] = field(default_factory=dict)


@dataclass(slots=True)
class TestRecord:
    name: str
    scenario: Scenario
    waypoints_sent: list[tuple[float, float]] = field(default_factory=list)
    waypoints_read_back: list[tuple[float, float]] = field(default_factory=list)
    read_back_after_clear: int = -1
    view: MccView = field(default_factory=MccView)
    wall_s: float = 0.0
    metrics: dict[str, object] = field(default_factory=dict)
    antenna_max_xte_m: float | None = None
    antenna_steered: bool = True
    notes: list[str] = field(default_factory=list)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def builtin_scenario_path(name: str) -> contextlib.AbstractContextManager[Path]:
    return resources.as_file(resources.files("altar.sim").joinpath("scenarios", f"{name}.toml"))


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
            view.aims.append((item.t_unix_s, s.lat_deg, s.lon_deg))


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


async def _run_test(
    name: str,
    scenario: str,
    out: Path,
    time_scale: float,
    calibration: Path,
    body: TestBody,
    controller: str | None,
) -> TestRecord:
    """One test: a simulated robot on the scenario's world, logging to out/NAME.csv, and an MCC
    session running `body`; the robot process ends whatever happens."""
    with builtin_scenario_path(scenario) as path:
        record = TestRecord(name.replace("test", "test "), load_scenario(path))
        law = controller or record.scenario.controller
        record.antenna_steered = estimator_for_controller(law) == "passthrough"
        # The worksheets' helmsman swings more than 1 m past the line after its turns (at the
        # antenna it steers by): the runtime's cross-track abort would stop test 1 midway, so
        # the reproduction turns it off (see docs/runtime.md).
        args = ["--scenario", str(path), "--time-scale", str(time_scale), "--max-xte-abort", "0"]
        args += ["--log", str(out / f"{name}.csv"), "--calibration", str(calibration)]
        if controller:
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


async def test1(
    out: Path, time_scale: float, calibration: Path, controller: str | None = None
) -> TestRecord:
    return await _run_test(
        "test1", "acceptance-test1", out, time_scale, calibration, _test1_body, controller
    )


async def test2(
    out: Path, time_scale: float, calibration: Path, controller: str | None = None
) -> TestRecord:
    return await _run_test(
        "test2", "acceptance-test2", out, time_scale, calibration, _test2_body, controller
    )


def auto_part(tr: Trajectory) -> Trajectory:
    """The rows logged in auto (mode 1): what r.1–r.3 are judged on."""
    idx = [i for i, m in enumerate(tr.mode) if m == 1]
    out = Trajectory()
    if not idx:
        return out
    for i in range(idx[0], idx[-1] + 1):
        out.append(
            tr.t[i],
            tr.x[i],
            tr.y[i],
            tr.heading[i],
            tr.v[i],
            tr.omega[i],
            tr.v_left[i],
            tr.v_right[i],
            tr.segment[i],
            tr.mode[i],
        )
    return out


def evaluate(record: TestRecord, out: Path, name: str) -> None:
    """Score the true trajectory's auto part against the route actually sent; write figures."""
    from altar.sim.plots import write_plots

    frame = LocalFrame.at(*record.scenario.origin)
    route = [frame.to_local(lat, lon) for lat, lon in record.waypoints_sent]
    tr = auto_part(Trajectory.read_csv(out / f"{name}.csv"))
    if len(tr) == 0 or len(route) < 2:
        record.notes.append("no auto run was logged")
        return
    scoring = score(tr, route, math.inf)
    record.metrics = scoring.metrics
    # r.1 as the worksheets measured it too, at the GPS antenna — meaningful where the robot
    # steers (and the MCC logged positions) by the antenna: the worksheets' pass-through chain.
    if record.antenna_steered:
        ant = score(antenna_track(tr, record.scenario.sensors.gps_antenna_m), route, math.inf)
        value = ant.metrics.get("max_xte_m")
        record.antenna_max_xte_m = float(value) if isinstance(value, int | float) else None
    t_start = tr.t[0]
    wall0 = record.view.first_wall.get("aim", 0.0)
    aims = []
    for t_wall, lat, lon in record.view.aims:
        x, y = frame.to_local(lat, lon)
        aims.append(AimSample(t_start + (t_wall - wall0), x, y, 0.0, 0.0, -1))
    sc = Scenario(
        name=f"acceptance {record.name}",
        origin=record.scenario.origin,
        waypoints=tuple(route),
        start=record.scenario.start,
        controller=record.scenario.controller,
        source=record.scenario.source,
    )
    write_plots(SimResult(sc, sc.controller, tr, aims), scoring, out / name)


def _mm(v: object) -> str:
    return "n/a" if not isinstance(v, int | float) else f"{v * 1000:.0f} mm"


def antenna_track(tr: Trajectory, antenna_m: tuple[float, float]) -> Trajectory:
    """The GPS antenna's true track (the lever arm applied to the centre's pose)."""
    ax, ay = antenna_m
    ant = Trajectory()
    for i in range(len(tr)):
        c, s = math.cos(tr.heading[i]), math.sin(tr.heading[i])
        ant.append(
            tr.t[i],
            tr.x[i] + c * ax - s * ay,
            tr.y[i] + s * ax + c * ay,
            tr.heading[i],
            tr.v[i],
            tr.omega[i],
            tr.v_left[i],
            tr.v_right[i],
            tr.segment[i],
            tr.mode[i],
        )
    return ant


def table_8_1(t1: TestRecord, t2: TestRecord, time_scale: float) -> str:
    m1, m2 = t1.metrics, t2.metrics

    def ok(flag: bool) -> str:
        return "Fulfilled" if flag else "Not fulfilled"

    def num(m: dict[str, object], key: str) -> float:
        v = m.get(key)
        return float(v) if isinstance(v, int | float) else math.inf

    def at_antenna(t: TestRecord, note: str) -> str:
        return f", {_mm(t.antenna_max_xte_m)} at the GPS antenna{note}" if t.antenna_steered else ""

    def unacquired(m: dict[str, object]) -> str:
        segs = m.get("segments")
        missed = [
            str(s["segment"] + 1)
            for s in (segs if isinstance(segs, list) else [])
            if isinstance(s, dict) and not s.get("acquired")
        ]
        return (
            f" (segment {', '.join(missed)} never within 55 mm: all its samples count)"
            if missed
            else ""
        )

    r1 = max(num(m1, "max_xte_m"), num(m2, "max_xte_m"))
    r2 = max(num(m1, "stop_error_m"), num(m2, "stop_error_m"))
    rev = int(num(m1, "wheel_reversals")) + int(num(m2, "wheel_reversals"))
    same = (
        t1.waypoints_read_back == t1.waypoints_sent and t2.waypoints_read_back == t2.waypoints_sent
    )
    c1 = same and t1.read_back_after_clear == 0 and t2.read_back_after_clear == 0
    c2 = all(t1.view.counts[s] > 0 for s in ("gps", "battery", "differential"))
    rates = []
    c3 = True
    for s, sid in (
        ("gps", SensorId.GPS),
        ("battery", SensorId.BATTERY),
        ("differential", SensorId.DIFFERENTIAL),
    ):
        v = t1.view
        span = v.last_wall.get(s, 0.0) - v.first_wall.get(s, 0.0)
        hz = (v.counts[s] - 1) / (span * time_scale) if span > 0 else 0.0
        want = SUBSCRIPTIONS[sid]
        rates.append(f"{s} {v.counts[s]} statuses at {hz:.2f} Hz robot time (asked {want:g} Hz)")
        c3 = c3 and abs(hz - want) <= 0.1 * want
    rows = [
        (
            "r.1",
            "Deviate less than 55 mm from line segment.",
            ok(r1 <= 0.055),
            [
                f"test 1: {_mm(m1.get('max_xte_m'))} at the true centre{unacquired(m1)}"
                + at_antenna(t1, " (where 8.2 measured it)"),
                f"test 2: {_mm(m2.get('max_xte_m'))} at the true centre{unacquired(m2)}"
                + at_antenna(t2, ""),
            ],
        ),
        (
            "r.2",
            "Drive to waypoint and stop within 55 mm of it.",
            ok(r2 <= 0.055),
            [
                f"stop distance of the true centre: test 1 {_mm(m1.get('stop_error_m'))}, "
                f"test 2 {_mm(m2.get('stop_error_m'))}"
            ],
        ),
        (
            "r.3",
            "Wheels must not turn opposite of each other.",
            ok(rev == 0),
            [
                f"reversal episodes in auto: test 1 {m1.get('wheel_reversals')}, "
                f"test 2 {m2.get('wheel_reversals')}"
            ],
        ),
        (
            "c.1",
            "Send, add and remove waypoints using WiFi.",
            ok(c1),
            [
                f"sent {len(t1.waypoints_sent)} + {len(t2.waypoints_sent)} waypoints, "
                f"read back identical: {'yes' if same else 'NO'}; left after clear: "
                f"{t1.read_back_after_clear} and {t2.read_back_after_clear}"
            ],
        ),
        (
            "c.2",
            "Get data from internal and external mounted sensors.",
            ok(c2),
            [
                f"test 1: GPS (external) {t1.view.counts['gps']}, Battery "
                f"{t1.view.counts['battery']} and Differential {t1.view.counts['differential']} "
                "(internal) statuses"
            ],
        ),
        ("c.3", "Return data periodic.", ok(c3), rates),
    ]
    width = max(len(r[1]) for r in rows)
    lines = [
        "Table 8.1. Status on requirement after tests (measured, simulated robot over TCP)",
        "",
    ]
    lines.append(f"{'req':<5}{'short description':<{width + 2}}status")
    lines.append("-" * (width + 22))
    for req, desc, status, measured in rows:
        lines.append(f"{req:<5}{desc:<{width + 2}}{status}")
        lines += [f"     {m}" for m in measured]
    return "\n".join(lines)


async def run_acceptance(out: Path, time_scale: float, controller: str | None = None) -> int:
    out.mkdir(parents=True, exist_ok=True)
    calibration = out / "calibration.toml"
    calibration.unlink(missing_ok=True)  # appendix B calibrates afresh
    t0 = time.monotonic()
    law = controller or "the scenarios' helmsman"
    print(
        f"Acceptance test (appendix B) on simulated robots at {time_scale:g}× real time, {law} …",
        flush=True,
    )
    r1 = await test1(out, time_scale, calibration, controller)
    print(f"  test 1 ran in {r1.wall_s:.1f} s wall", flush=True)
    r2 = await test2(out, time_scale, calibration, controller)
    print(f"  test 2 ran in {r2.wall_s:.1f} s wall", flush=True)
    evaluate(r1, out, "test1")
    evaluate(r2, out, "test2")
    print()
    print(table_8_1(r1, r2, time_scale))
    for r in (r1, r2):
        for note in r.notes:
            print(f"note ({r.name}): {note}")
    print(
        f"\nTrue trajectories, figures 8.1–8.8 and the calibration file are in {out}/ "
        f"(whole run {time.monotonic() - t0:.1f} s wall)."
    )
    return 0
