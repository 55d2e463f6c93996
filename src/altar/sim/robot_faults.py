"""Each fault measured through the running robot: `altar robot --scenario` in-process, an MCC on
loopback TCP, the fault injected through the byte-level emulators (`[faults]`) or the MCC link.

A straight 300 m line driven in auto by the `default` law at full speed. At FAULT_AT_S robot
seconds (cruising at 2.59 m/s) the fault starts and lasts `for_s`. Measured:

- detection: from the fault to the first system error the robot sends (robot time, the error's
  own stamp);
- the system errors sent to the MCC while it stops;
- stopping distance: from the TRUE position at the fault to where the TRUE vehicle stands still
  (|v| < 0.01 m/s for 0.5 s);
- by itself: once the fault has ended, how long until the device's data flows again (robot s),
  and whether the vehicle moved again without an MCC;
- the MCC: whether Set mode 1 is then accepted and the vehicle drives on.

The link timeout is wall time in the runtime (docs/protocol.md); it is set to 5 robot seconds
(5 / time scale wall seconds) so the figure is the one a robot at time scale 1 has.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
import socket
import struct
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from altar.client import CommandRefused, MccClient
from altar.protocol import Mode
from altar.runtime.simulated import SimulatedRobot, SimulatedRobotOptions
from altar.sim.faults import parse_faults
from altar.sim.scenario import Scenario, parse_scenario

FAULT_AT_S = 20.0
LINK_TIMEOUT_S = 5.0
#: Standing still: |v| below this (m/s) for STILL_S robot seconds.
STILL_MPS = 0.01
STILL_S = 0.5
#: How long (robot s) to wait for each phase before calling it "never".
PHASE_S = 12.0
#: The time scale the bench runs the robot at.
DEFAULT_TIME_SCALE = 4.0


@dataclass(frozen=True, slots=True)
class FaultCase:
    """One row: a `[faults]` entry (device, kind and its keys), or an action of the world or the
    MCC (`bumper`, `battery`, `abort`, `mcc_silent`, `mcc_reset`), for `for_s` robot seconds."""

    name: str
    for_s: float
    device: str | None = None
    kind: str | None = None
    keys: dict[str, Any] = field(default_factory=dict)
    action: str | None = None

    def faults_table(self, at_s: float = FAULT_AT_S) -> dict[str, Any]:
        if self.device is None:
            return {}
        entry = {"kind": self.kind, "at_s": at_s, "for_s": self.for_s, **self.keys}
        return {self.device: [entry]}

    @property
    def data_topic(self) -> str | None:
        """The runtime topic whose samples say the device is back."""
        return {"gps": "gps_position", "compass": "heading", "base": "velocity"}.get(
            self.device or ""
        )


CASES: tuple[FaultCase, ...] = (
    FaultCase("GPS unplugged (pty closes)", 6.0, "gps", "unplug"),
    FaultCase("GPS silent", 6.0, "gps", "silence"),
    FaultCase("GPS garbage", 6.0, "gps", "garbage"),
    FaultCase("GPS falls to RTK float", 6.0, "gps", "float"),
    FaultCase("compass unplugged", 4.0, "compass", "unplug"),
    FaultCase("compass silent", 4.0, "compass", "silence"),
    FaultCase("compass garbage", 4.0, "compass", "garbage"),
    FaultCase("base UDP loss 100 %", 4.0, "base", "loss", {"pct": 100.0}),
    FaultCase(
        "base feedback lost (loss 100 % from the base)",
        4.0,
        "base",
        "loss",
        {"pct": 100.0, "direction": "from_base"},
    ),
    FaultCase("base UDP loss 30 %", 6.0, "base", "loss", {"pct": 30.0}),
    FaultCase("base UDP delay 0.05 s", 6.0, "base", "delay", {"delay_s": 0.05}),
    FaultCase("base UDP delay 0.2 s", 6.0, "base", "delay", {"delay_s": 0.2}),
    FaultCase("base UDP duplication 30 %", 6.0, "base", "duplicate", {"pct": 30.0}),
    FaultCase("base UDP reorder 30 %", 6.0, "base", "reorder", {"pct": 30.0}),
    FaultCase("base reboot (off 3 s)", 3.0, "base", "reboot"),
    FaultCase("MCC silent (link stalls)", 8.0, action="mcc_silent"),
    FaultCase("MCC connection reset", 8.0, action="mcc_reset"),
    FaultCase("bumper pressed", 1.0, action="bumper"),
    FaultCase("battery low (hold)", 4.0, action="battery"),
    FaultCase("MCC Abort", 1.0, action="abort"),
)


@dataclass(frozen=True, slots=True)
class RobotFaultFigure:
    name: str
    speed_at_fault_mps: float
    #: Fault → first system error sent (robot s); None: none sent.
    detection_s: float | None
    codes: tuple[int, ...]
    #: None: the vehicle did not stop.
    stop_distance_m: float | None
    #: Largest |y| of the true centre off the line between the fault and the stop (m).
    max_off_line_m: float
    #: Fault end → the device's data flowing again (robot s); None: not a device, or never.
    data_back_s: float | None
    moved_by_itself: bool
    #: Set mode 1 after the fault: accepted (and the vehicle drove), or the refusal.
    mcc_resume: str
    #: Each code's first time after the fault (robot s).
    code_times: tuple[tuple[int, float], ...] = ()

    def after(self, code: int) -> float | None:
        """When `code` was first sent after the fault (robot s), None if never."""
        return next((t for c, t in self.code_times if c == code), None)


def scenario_for(case: FaultCase, at_s: float = FAULT_AT_S) -> Scenario:
    data: dict[str, Any] = {
        "name": f"fault-{case.name}",
        "origin": {"lat": 57.0147, "lon": 9.986},
        "waypoints": [[0.0, 0.0], [300.0, 0.0]],
        "controller": "default",
        "duration_limit_s": 300.0,
    }
    table = case.faults_table(at_s)
    if table:
        parse_faults(table)  # the case itself must be valid
        data["faults"] = table
    return parse_scenario(data, f"<fault case {case.name}>")


class _Watch:
    """What the robot and the world do, sampled on each control tick (robot time)."""

    def __init__(self, robot: SimulatedRobot) -> None:
        self.robot = robot
        self.errors: list[tuple[float, int]] = []
        self.received: list[tuple[float, int]] = []
        robot.runtime.topics.system_error.subscribe(
            lambda m: self.errors.append((m.t_s, int(m.code)))
        )

    @property
    def t(self) -> float:
        return self.robot.world.t

    def speed(self) -> float:
        return abs(self.robot.world.true_speeds()[0])

    def xy(self) -> tuple[float, float]:
        st = self.robot.world.state
        return st.x_m, st.y_m

    async def until(self, cond: Callable[[], bool], robot_s: float) -> bool:
        """Wait (polling) until cond() or robot_s of robot time; bounded in wall time too."""
        loop = asyncio.get_running_loop()
        t_end = self.t + robot_s
        wall_end = loop.time() + 4.0 * robot_s / self.robot.options.time_scale + 10.0
        while not cond():
            if self.t >= t_end or loop.time() > wall_end:
                return False
            await asyncio.sleep(0.005)
        return True


async def _connect(robot: SimulatedRobot, watch: _Watch, keepalive: bool = True) -> MccClient:
    return await MccClient.connect(
        "127.0.0.1",
        robot.port,
        keepalive_s=0.25 / robot.options.time_scale if keepalive else None,
        on_system_error=lambda c: watch.received.append((watch.t, c)),
    )


def _reset(client: MccClient) -> None:
    """Close the TCP connection with a RST (SO_LINGER 0), as a dropped link does."""
    writer = client._writer
    sock = writer.get_extra_info("socket")
    if sock is not None:
        with contextlib.suppress(OSError):
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
    writer.transport.abort()


async def _keepalive(client: MccClient, period_s: float) -> None:
    while True:
        with contextlib.suppress(Exception):
            await client.get_mode()
        await asyncio.sleep(period_s)


async def measure_case(
    case: FaultCase, time_scale: float = DEFAULT_TIME_SCALE, at_s: float = FAULT_AT_S
) -> RobotFaultFigure:
    """Run one case through the simulated robot and measure it (the fault at `at_s` robot s)."""
    sc = scenario_for(case, at_s)
    robot = SimulatedRobot(
        SimulatedRobotOptions(
            scenario=sc,
            time_scale=time_scale,
            listen_port=0,
            calibrated=True,
            preload_route=True,
            link_timeout_s=LINK_TIMEOUT_S / time_scale,
            battery_low_hold=True,
        )
    )
    # The world's state when the injector switches the fault on (exactly at its time).
    at_fault: list[tuple[float, float, float, float]] = []

    def on_fault(ev: Any) -> None:
        if ev.started and not at_fault:
            st = robot.world.state
            at_fault.append((ev.t_s, st.x_m, st.y_m, abs(robot.world.true_speeds()[0])))

    robot.faults.listener = on_fault
    await robot.start()
    watch = _Watch(robot)
    clients: list[MccClient] = []
    pinger: asyncio.Task[None] | None = None
    try:
        silent = case.action == "mcc_silent"
        client = await _connect(robot, watch, keepalive=not silent)
        clients.append(client)
        if silent:  # our own keep-alive, which the fault stops
            pinger = asyncio.create_task(_keepalive(client, 0.25 / time_scale))
        await client.set_mode(Mode.AUTO)
        if not await watch.until(lambda: watch.t >= at_s, at_s + 5.0):
            raise RuntimeError(f"{case.name}: the robot clock never reached {at_s} s")
        t_fault = watch.t
        x0, y0 = watch.xy()
        v0 = watch.speed()
        if at_fault:  # a [faults] entry: the injector's own instant
            t_fault, x0, y0, v0 = at_fault[0]
        base = robot.base_emulator.base
        if case.action == "bumper":
            base.bumpers = (True, False)
        elif case.action == "battery":
            base.set_battery_pct(10.0)
        elif case.action == "abort":
            await client.abort()
        elif case.action == "mcc_silent" and pinger is not None:
            pinger.cancel()
        elif case.action == "mcc_reset":
            _reset(client)
        t_end = t_fault + case.for_s
        # The device's samples from the fault on (robot time of each), to see them come back.
        samples: list[float] = []
        topic = getattr(robot.runtime.topics, case.data_topic) if case.data_topic else None
        if topic is not None:
            topic.subscribe(lambda _m: samples.append(float(topic.latest_t_s)))
        # Phase 1: until the vehicle stands still, or the fault is over and a while more.
        max_off = 0.0
        still_since: float | None = None
        t_stop: float | None = None
        stop_xy = (x0, y0)

        def stopped() -> bool:
            nonlocal max_off, still_since, t_stop, stop_xy
            max_off = max(max_off, abs(watch.xy()[1]))
            if watch.speed() < STILL_MPS:
                still_since = watch.t if still_since is None else still_since
                if watch.t - still_since >= STILL_S:
                    t_stop, stop_xy = watch.t, watch.xy()
                    return True
            else:
                still_since = None
            return False

        await watch.until(stopped, case.for_s + STILL_S + 8.0)
        # The fault ends.
        await watch.until(lambda: watch.t >= t_end, case.for_s + PHASE_S)
        if case.action == "bumper":
            base.bumpers = (False, False)
        elif case.action == "battery":
            base.set_battery_pct(100.0)
        elif case.action == "mcc_silent":
            pinger = asyncio.create_task(_keepalive(client, 0.25 / time_scale))
        elif case.action == "mcc_reset":
            client = await _connect(robot, watch)
            clients.append(client)
        data_back: float | None = None
        if topic is not None:

            def back() -> bool:
                return any(t > t_end for t in samples)

            if await watch.until(back, PHASE_S):
                data_back = min(t for t in samples if t > t_end) - t_end
        # Standing, it must stay standing without an MCC (2 s after the data is back).
        moved = False
        if t_stop is not None:
            moved = await watch.until(lambda: watch.speed() > 0.1, 2.0)
        # The MCC: Set mode 1 (auto) again, and the vehicle must drive.
        if t_stop is None:
            resume = "not stopped: drives on"
        else:
            try:
                await client.set_mode(Mode.AUTO)
            except CommandRefused as e:
                resume = f"Set mode 1 refused: {e}"
            else:
                t_resume = watch.t
                drove = await watch.until(lambda: watch.speed() > 0.5, 8.0)
                again = sorted({c for t, c in watch.errors if t >= t_resume})
                if drove:
                    resume = "Set mode 1 resumes"
                elif again:
                    codes_again = " ".join(f"0x{c:02x}" for c in again)
                    resume = f"Set mode 1 accepted, stops again at once ({codes_again})"
                else:
                    resume = "Set mode 1 accepted, no motion"
        codes: list[int] = []
        times: list[tuple[int, float]] = []
        detection: float | None = None
        horizon = (t_stop if t_stop is not None else t_end) + 1.0
        for t, code in watch.errors:
            # The world steps in 10 ms and may be up to 5 ms ahead of the robot's clock, which
            # stamps the errors: an error in the same instant may carry a stamp just before.
            if t_fault - 0.01 <= t <= horizon:
                if detection is None:
                    detection = max(0.0, t - t_fault)
                if code not in codes:
                    codes.append(code)
                    times.append((code, max(0.0, t - t_fault)))
        distance = None if t_stop is None else math.hypot(stop_xy[0] - x0, stop_xy[1] - y0)
        return RobotFaultFigure(
            case.name,
            v0,
            detection,
            tuple(codes),
            distance,
            max_off,
            data_back,
            moved,
            resume,
            tuple(times),
        )
    finally:
        if pinger is not None:
            pinger.cancel()
        for c in clients:
            with contextlib.suppress(Exception):
                await c.close()
        await robot.stop()


def measure(case: FaultCase, time_scale: float = DEFAULT_TIME_SCALE) -> RobotFaultFigure:
    return asyncio.run(measure_case(case, time_scale))


#: Rows of docs/safety.md: the nearest ArduPilot Rover failsafe (its documentation's defaults).
ARDUPILOT: dict[str, str] = {
    "GPS": "EKF failsafe: variance above `FS_EKF_THRESH` (0.8) for 1 s → `FS_EKF_ACTION` (Hold)",
    "GPS falls to RTK float": "none specific (only the EKF variance check)",
    "compass": "the same EKF failsafe (compass variance)",
    "base UDP loss 100 %": "main-loop lockup disarms after 0.2 s (no motor-feedback failsafe)",
    "MCC": "GCS failsafe `FS_GCS_ENABLE` after `FS_TIMEOUT` (1.5 s) → `FS_ACTION` (Hold/RTL)",
    "bumper pressed": "no bumper input (proximity avoidance only)",
    "battery low (hold)": "`BATT_LOW_VOLT` for `BATT_LOW_TIMER` (10 s) → `BATT_FS_LOW_ACT`",
    "MCC Abort": "mode change to Hold",
}


def ardupilot_for(name: str) -> str:
    if name in ARDUPILOT:
        return ARDUPILOT[name]
    if name.startswith(("base feedback lost", "base reboot")):
        return ARDUPILOT["base UDP loss 100 %"]
    for prefix in ("GPS", "compass", "MCC"):
        if name.startswith(prefix) and not name.startswith("MCC Abort"):
            return ARDUPILOT[prefix]
    return "–"


def by_itself(f: RobotFaultFigure) -> str:
    if f.stop_distance_m is None:
        return "nothing to recover: it drives on"
    back = "" if f.data_back_s is None else f"data back {f.data_back_s:.2f} s after the fault; "
    return back + ("**moved by itself**" if f.moved_by_itself else "stays standing")


def markdown_table(figures: list[RobotFaultFigure]) -> str:
    head = (
        "| fault | detection (robot s) | system errors | stopping distance (m) | "
        "recovers by itself | waits for the MCC | ArduPilot Rover equivalent |\n"
        "|---|---|---|---|---|---|---|\n"
    )
    rows = []
    for f in figures:
        codes = " ".join(f"0x{c:02x}" for c in f.codes) or "–"
        rows.append(
            "| "
            + " | ".join(
                (
                    f.name,
                    "–" if f.detection_s is None else f"{f.detection_s:.2f}",
                    codes,
                    "no stop" if f.stop_distance_m is None else f"{f.stop_distance_m:.2f}",
                    by_itself(f),
                    f.mcc_resume,
                    ardupilot_for(f.name),
                )
            )
            + " |"
        )
    return head + "\n".join(rows) + "\n"


__all__ = ["CASES", "FAULT_AT_S", "FaultCase", "RobotFaultFigure", "measure", "measure_case"]
