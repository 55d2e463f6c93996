"""The crash test: SIGKILL `altar robot` at random moments while its world keeps running, start it
again, and check what it kept (docs/runtime.md, "Persistent state").

A scripted MCC, not part of the runtime. The world — `altar world`: the simulated devices behind
their byte-level emulators, the robuBOX's 1 s watchdog included — runs in a process of its own
and outlives every robot. Each robot is `altar robot --config ROBOT.toml --state DIR`; each
session of the MCC:

1. after a restart, checks the robot came back as the contract says: system error 0x09 before any
   answer, mode 2, standing, the route a prefix of the one sent (at least every waypoint whose
   Add was acknowledged), the cursor where it was seen last (or the next segment), 0x09 again
   1 s later;
2. commands: sends the waypoints missing (sometimes Clear and the whole route again), sets auto,
   checks the first Guidance in auto is on the kept cursor, and watches it drive (Clear and
   resend once the route is finished);
3. is cut by SIGKILL after a seeded random delay — in an upload, a state write, a segment change.

Every check failed raises `KillTestError` naming the kill and the moment.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
import os
import random
import signal
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from altar.client import ConnectionLost, MccClient
from altar.estimation.calibration import CompassCalibration, dump_calibration
from altar.geo import LocalFrame
from altar.protocol import DifferentialStatus, GuidanceStatus, SensorId
from altar.protocol.codes import NO_SEGMENT

ORIGIN = (57.0147, 9.986)
#: Back-and-forth rows (local metres, east and north): 29 short segments, so that kills a few
#: seconds apart find the cursor on many of them.
ROW_M = 6.0
ROWS = 15
SPACING_M = 3.0
RESTART_CODE = 0x09
#: Wall seconds a kill waits for the cursor to move on before it falls anyway.
SEGMENT_WAIT_S = 30.0
#: Wall seconds a robot may take to open its MCC port (a loaded 2-core machine).
START_TIMEOUT_S = 60.0


class KillTestError(AssertionError):
    """The robot did not keep or resume its mission as it should have."""


def route_local() -> list[tuple[float, float]]:
    pts: list[tuple[float, float]] = []
    for r in range(ROWS):
        y = r * SPACING_M
        xs = (0.0, ROW_M) if r % 2 == 0 else (ROW_M, 0.0)
        pts.extend((x, y) for x in xs)
    return pts


def route_latlon() -> list[tuple[float, float]]:
    frame = LocalFrame.at(*ORIGIN)
    return [frame.to_latlon(x, y) for x, y in route_local()]


def scenario_toml() -> str:
    pts = ", ".join(f"[{x}, {y}]" for x, y in route_local())
    return (
        'name = "kill-test"\n'
        f"waypoints = [{pts}]\n"
        f"[origin]\nlat = {ORIGIN[0]}\nlon = {ORIGIN[1]}\n"
        "[start]\nx = 0.0\ny = 0.0\nheading_deg = 0.0\n"
    )


@dataclass(slots=True)
class KillTestReport:
    kills: int = 0
    restarts_checked: int = 0
    #: What each kill interrupted: "upload", "clear", "auto", "driving".
    moments: dict[str, int] = field(default_factory=dict)
    #: Wall seconds from launching a robot to its MCC port open (each start).
    start_s: list[float] = field(default_factory=list)
    #: Kept route lengths and cursors seen after each restart.
    kept: list[tuple[int, int]] = field(default_factory=list)
    segments_driven: int = 0
    #: Kills that waited for a segment change in vain, each with the stops seen in auto.
    no_segment_change: list[list[list[int]]] = field(default_factory=list)
    #: A truncated state file came back from its previous copy; with none, exit 2.
    garbled_checked: bool = False


@dataclass(slots=True)
class _Mission:
    """What the MCC knows: acknowledged waypoints, the cursor last seen, a clear in flight."""

    acked: int = 0
    cursor_seen: int = 0
    clear_in_flight: bool = False
    moment: str = "start"
    #: The system errors before each stop in auto (a failsafe, link loss).
    stops: list[list[int]] = field(default_factory=list)


class _Robot:
    def __init__(self, config: Path, state: Path) -> None:
        self.config = config
        self.state = state
        self.proc: asyncio.subprocess.Process | None = None
        self.port = 0

    async def start(self, log: Path | None = None) -> float:
        t0 = time.monotonic()
        err = open(log, "wb") if log is not None else None  # noqa: SIM115 (the child holds it)
        self.proc = await asyncio.create_subprocess_exec(
            sys.executable,
            "-m",
            "altar",
            "robot",
            "--config",
            str(self.config),
            "--state",
            str(self.state),
            "--no-record",
            stdout=asyncio.subprocess.PIPE,
            stderr=err if err is not None else asyncio.subprocess.DEVNULL,
            start_new_session=True,
        )
        if err is not None:
            err.close()
        assert self.proc.stdout is not None
        deadline = t0 + START_TIMEOUT_S
        while True:
            line = await asyncio.wait_for(
                self.proc.stdout.readline(), max(0.1, deadline - time.monotonic())
            )
            if not line:
                raise KillTestError(f"altar robot exited ({await self.proc.wait()}) at start")
            if b"MCC port open" in line:
                self.port = int(line.decode().rsplit(":", 1)[1])
                return time.monotonic() - t0

    def kill(self) -> None:
        if self.proc is not None and self.proc.returncode is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(self.proc.pid, signal.SIGKILL)

    async def wait(self) -> None:
        if self.proc is not None:
            with contextlib.suppress(ProcessLookupError):
                await self.proc.wait()

    async def stop(self) -> int:
        assert self.proc is not None
        os.killpg(self.proc.pid, signal.SIGTERM)
        return await asyncio.wait_for(self.proc.wait(), 20)


async def _world(workdir: Path) -> tuple[asyncio.subprocess.Process, Path]:
    """`altar world` on the kill test's scenario, until SIGTERM: (the process, its robot.toml)."""
    scenario = workdir / "world.toml"
    scenario.write_text(scenario_toml(), encoding="utf-8")
    devices = workdir / "devices"
    devices.mkdir(exist_ok=True)
    config = devices / "robot.toml"
    proc = await asyncio.create_subprocess_exec(
        sys.executable,
        "-m",
        "altar",
        "world",
        "--scenario",
        str(scenario),
        "--robot-toml",
        str(config),
        "--mcc-listen",
        "127.0.0.1:0",
        stdout=asyncio.subprocess.PIPE,
        stderr=asyncio.subprocess.DEVNULL,
        start_new_session=True,
    )
    assert proc.stdout is not None
    deadline = time.monotonic() + START_TIMEOUT_S
    while True:
        line = await asyncio.wait_for(proc.stdout.readline(), max(0.1, deadline - time.monotonic()))
        if not line:
            raise KillTestError(f"altar world exited ({await proc.wait()}) before its robot.toml")
        if b"robot.toml written to" in line:
            return proc, config


class _Session:
    """One MCC session against one robot, until the robot is killed."""

    def __init__(
        self, client: MccClient, route: list[tuple[float, float]], errors: list[int]
    ) -> None:
        self.c = client
        self.route = route
        self.errors = errors
        self.guidance: GuidanceStatus | None = None
        self.speeds: list[float] = []
        self._watch = asyncio.create_task(self._statuses())

    async def _statuses(self) -> None:
        async for item in self.c.statuses():
            s = item.status
            if isinstance(s, GuidanceStatus):
                self.guidance = s
            elif isinstance(s, DifferentialStatus):
                self.speeds.append(abs(s.linear_mps))

    async def next_guidance(self, timeout_s: float = 5.0) -> GuidanceStatus:
        self.guidance = None
        deadline = time.monotonic() + timeout_s
        while self.guidance is None:
            if time.monotonic() > deadline:
                raise KillTestError("no Guidance status")
            await asyncio.sleep(0.02)
        return self.guidance

    def close(self) -> None:
        self._watch.cancel()


async def _check_restart(s: _Session, m: _Mission, kill: int, report: KillTestReport) -> None:
    """The robot after kill number `kill`: as the contract says, or KillTestError."""

    def fail(what: str) -> KillTestError:
        return KillTestError(f"after kill {kill} (during {m.moment}): {what}")

    mode = await s.c.get_mode()
    # 0x09 is written on connecting, before any answer: it is here once one has come back.
    if not s.errors or s.errors[0] != RESTART_CODE:
        raise fail(f"no system error 0x09 on connecting (got {s.errors})")
    if mode != 2:
        raise fail(f"mode {mode}, not 2")
    kept = list((await s.c.get_waypoints()).points)
    # A Clear sent but not answered may or may not have been applied.
    floor = 0 if m.clear_in_flight else m.acked
    if kept != s.route[: len(kept)] or len(kept) < floor:
        raise fail(f"kept {len(kept)} waypoints, {m.acked} acknowledged (or not a prefix)")
    g = await s.next_guidance()
    cursor = 0 if g.segment_index == NO_SEGMENT else g.segment_index
    if g.segment_index == NO_SEGMENT and len(kept) >= 2:
        cursor = len(kept) - 1  # past the last segment: the cursor rests on the last waypoint
    low = 0 if m.clear_in_flight else m.cursor_seen
    if not low <= cursor <= m.cursor_seen + 1:
        raise fail(f"cursor {cursor}, last seen {m.cursor_seen}")
    deadline = time.monotonic() + 3.0
    while s.errors.count(RESTART_CODE) < 2:
        if time.monotonic() > deadline:
            raise fail("0x09 was not repeated within 3 s")
        await asyncio.sleep(0.05)
    # Standing: the vehicle the base's watchdog is braking comes to rest and is never driven.
    deadline = time.monotonic() + 3.0
    while not s.speeds or max(s.speeds[-5:]) > 0.05:
        if time.monotonic() > deadline:
            raise fail(f"not standing: speeds {s.speeds[-5:]}")
        await asyncio.sleep(0.05)
    if any(b > a + 0.05 for a, b in zip(s.speeds, s.speeds[1:], strict=False)):
        raise fail("the vehicle sped up before an MCC commanded")
    m.acked, m.cursor_seen, m.clear_in_flight = len(kept), cursor, False
    report.restarts_checked += 1
    report.kept.append((len(kept), cursor))


async def _command(s: _Session, m: _Mission, rng: random.Random, report: KillTestReport) -> None:
    """Upload what is missing, set auto, drive; Clear + resend when finished. Until killed."""
    finished = m.acked >= 2 and m.cursor_seen >= m.acked - 1
    if m.acked and (finished or rng.random() < 0.1):
        await _clear(s, m)
    while True:
        m.moment = "upload"
        for lat, lon in s.route[m.acked :]:
            await s.c.add_waypoint(lat, lon)
            m.acked += 1
        m.moment = "auto"
        kept_cursor = m.cursor_seen
        await s.c.set_mode(1)
        g = await s.next_guidance()
        while g.mode != 1:
            g = await s.next_guidance()
        # From the kept cursor: its segment, or the next when the vehicle stands past the kept
        # one's change point (the chain advances on its first cycle), never back to the start.
        if g.segment_index not in (kept_cursor, kept_cursor + 1):
            raise KillTestError(f"auto resumed on segment {g.segment_index}, not {kept_cursor}")
        m.moment = "driving"
        while True:
            g = await s.next_guidance()
            if g.segment_index != NO_SEGMENT and g.segment_index > m.cursor_seen:
                report.segments_driven += g.segment_index - m.cursor_seen
                m.cursor_seen = g.segment_index
            if g.mode != 1 or g.segment_index == NO_SEGMENT:
                if g.mode != 1:
                    m.stops.append(s.errors[-2:])
                    del m.stops[:-5]
                break  # finished (or stopped): start the route again
        await _clear(s, m)


async def _segment_change(driver: asyncio.Task[None], m: _Mission) -> bool:
    """Until the MCC sees the cursor move on; False if it did not within SEGMENT_WAIT_S (the
    kill then falls at that moment, and the report counts it with the stops seen)."""
    start = m.cursor_seen
    deadline = time.monotonic() + SEGMENT_WAIT_S
    while m.cursor_seen == start or m.moment != "driving":
        if driver.done():
            driver.result()
            return True
        if time.monotonic() > deadline:
            return False
        await asyncio.sleep(0.01)
    return True


async def _clear(s: _Session, m: _Mission) -> None:
    m.moment = "clear"
    m.clear_in_flight = True
    await s.c.clear_waypoints()
    m.acked, m.cursor_seen, m.clear_in_flight = 0, 0, False


async def run_kill_test(
    workdir: Path,
    kills: int,
    seed: int,
    progress: Callable[[str], None] | None = None,
    max_delay_s: float = 6.0,
) -> KillTestReport:
    """Kill `altar robot` `kills` times at seeded random moments; check every restart."""
    rng = random.Random(seed)
    report = KillTestReport()
    world, config = await _world(workdir)
    state = workdir / "state"
    state.mkdir(exist_ok=True)
    # The world's compass has no mounting offset: the true calibration, as mode 3 would find.
    (state / "calibration.toml").write_text(
        dump_calibration(CompassCalibration(heading_offset_deg=0.0, source="kill test")),
        encoding="utf-8",
    )
    route = route_latlon()
    m = _Mission()
    robot = _Robot(config, state)
    try:
        for k in range(kills + 1):
            report.start_s.append(await robot.start())
            errors: list[int] = []
            # The client's keepalive keeps the link watchdog (5 wall s) fed between commands.
            c = await MccClient.connect("127.0.0.1", robot.port, on_system_error=errors.append)
            s = _Session(c, route, errors)
            try:
                await c.subscribe(SensorId.GUIDANCE, hz=20)
                await c.subscribe(SensorId.DIFFERENTIAL, hz=20)
                if k > 0:
                    await _check_restart(s, m, k, report)
                if k == kills:
                    break
                # Some early (an upload, a clear, setting auto), some just after a segment
                # change (the cursor's write), the others while driving.
                draw = rng.random()
                delay = rng.uniform(0.0, 0.08) if draw < 0.4 else rng.uniform(0.3, max_delay_s)
                at_change = 0.4 <= draw < 0.7
                if at_change:
                    delay = rng.uniform(0.0, 0.1)
                driver = asyncio.create_task(_command(s, m, rng, report))
                if at_change and not await _segment_change(driver, m):
                    report.no_segment_change.append(list(m.stops))
                done, _ = await asyncio.wait({driver}, timeout=delay)
                if driver in done:
                    driver.result()  # a failed check ends the test with its own message
                robot.kill()
                await robot.wait()
                with contextlib.suppress(ConnectionLost, ConnectionError, asyncio.CancelledError):
                    driver.cancel()
                    await driver
                report.kills += 1
                report.moments[m.moment] = report.moments.get(m.moment, 0) + 1
                if progress is not None:
                    progress(
                        f"kill {k + 1}/{kills} during {m.moment} after {delay:.2f} s "
                        f"({m.acked} waypoints acknowledged, cursor seen on {m.cursor_seen})"
                    )
            finally:
                s.close()
                with contextlib.suppress(Exception):
                    await c.close()
        if await robot.stop() != 0:
            raise KillTestError("the last robot did not stop cleanly on SIGTERM")
        await _bad_state_file(robot, route, workdir)
        report.garbled_checked = True
    finally:
        robot.kill()
        await robot.wait()
        with contextlib.suppress(ProcessLookupError):
            os.killpg(world.pid, signal.SIGTERM)
        try:
            await asyncio.wait_for(world.wait(), 10)
        except TimeoutError:
            os.killpg(world.pid, signal.SIGKILL)
            await world.wait()
    return report


async def _bad_state_file(robot: _Robot, route: list[tuple[float, float]], workdir: Path) -> None:
    """A truncated state.json: the robot starts from the previous good copy, with 0x09 and a log
    line saying so; with no good copy it exits 2 naming the file."""
    path = robot.state / "state.json"
    text = path.read_text(encoding="utf-8")
    path.write_text(text[: len(text) // 2], encoding="utf-8")
    log = workdir / "garbled.log"
    await robot.start(log)
    errors: list[int] = []
    c = await MccClient.connect(
        "127.0.0.1", robot.port, keepalive_s=None, on_system_error=errors.append
    )
    try:
        mode = await c.get_mode()
        kept = list((await c.get_waypoints()).points)
    finally:
        await c.close()
    if await robot.stop() != 0:
        raise KillTestError("the robot on the previous copy did not stop cleanly")
    said = log.read_text(encoding="utf-8", errors="replace")
    if errors[:1] != [RESTART_CODE] or mode != 2 or kept != route[: len(kept)]:
        raise KillTestError(f"truncated state: errors {errors}, mode {mode}, {len(kept)} kept")
    if "previous good copy" not in said:
        raise KillTestError(f"truncated state: no log line about the previous copy: {said!r}")
    # Neither copy good: exit 2, one line naming the file.
    path.write_text("{", encoding="utf-8")
    path.with_name(path.name + ".prev").write_text("", encoding="utf-8")
    proc = await asyncio.create_subprocess_exec(
        sys.executable,
        "-m",
        "altar",
        "robot",
        "--config",
        str(robot.config),
        "--state",
        str(robot.state),
        stdout=asyncio.subprocess.DEVNULL,
        stderr=asyncio.subprocess.PIPE,
    )
    _, err = await asyncio.wait_for(proc.communicate(), START_TIMEOUT_S)
    lines = err.decode(errors="replace").strip().splitlines()
    if proc.returncode != 2 or len(lines) != 1 or str(path) not in lines[0]:
        raise KillTestError(f"no good copy: exit {proc.returncode}, said {lines}")


def moments_line(report: KillTestReport) -> str:
    return ", ".join(f"{k} {v}" for k, v in sorted(report.moments.items()))


def median(xs: list[float]) -> float:
    ys = sorted(xs)
    return ys[len(ys) // 2] if ys else math.nan
