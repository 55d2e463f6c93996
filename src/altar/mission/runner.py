"""The shell of `altar mcc run`: moves statuses from the client into `MissionRun` and prints.

The route is already on the robot and verified when `drive_route` is called. It subscribes
Guidance and Differential, sets auto and stays connected — the client's keep-alive (Get mode
when idle) is what keeps a robot with link_loss = hold driving past its link timeout,
which a one-shot `altar mcc mode set auto` cannot. Progress goes to stderr: a tqdm bar on a
terminal, otherwise one line per segment and at most every `line_every_s`.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
import shutil
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import IO, Any

from altar.client import CommandRefused, ConnectionLost, MccClient
from altar.geo import LocalFrame
from altar.mission.run import Ending, MissionRun, Outcome, Progress, RunParams, segment_lengths
from altar.protocol import DifferentialStatus, GuidanceStatus, Mode, PoseStatus, SensorId
from altar.protocol.codes import ResponseCode

#: Exit status per outcome (`altar mcc run --help`).
EXIT_CODES: dict[Outcome, int] = {
    Outcome.FINISHED: 0,
    Outcome.INTERRUPTED: 1,
    Outcome.FAILSAFE: 3,
    Outcome.RESTARTED: 4,
    Outcome.LINK_LOST: 4,
}


@dataclass(frozen=True, slots=True)
class RunOptions:
    status_hz: float = 5.0
    #: Without a terminal, a progress line at least this often (and at every new segment).
    line_every_s: float = 10.0
    #: Draw a tqdm bar (default: when stderr is a terminal).
    bar: bool | None = None
    #: The watchdog's silence limit (no Guidance status), seconds.
    status_timeout_s: float = 3.0


def route_params(points: Sequence[tuple[float, float]], status_timeout_s: float) -> RunParams:
    frame = LocalFrame.at(*points[0])
    local = [frame.to_local(lat, lon) for lat, lon in points]
    return RunParams(segment_lengths(local), status_timeout_s=status_timeout_s)


class _Printer:
    """Progress on stderr: a bar on a terminal, plain lines elsewhere (logs, pipes, tests)."""

    def __init__(self, err: IO[str], bar: bool, every_s: float) -> None:
        self.err = err
        self.every_s = every_s
        self._last_line_t: float | None = None
        self._last_segment = 0
        self._bar: Any = None
        if bar:
            from tqdm import tqdm

            # A terminal that reports no size (0 columns) would get an empty bar.
            columns = shutil.get_terminal_size((80, 24)).columns or 80
            self._bar = tqdm(
                total=100.0,
                file=err,
                bar_format="{desc} |{bar}|",
                ncols=max(60, columns),
            )

    def show(self, t_s: float, p: Progress, final: bool = False) -> None:
        if self._bar is not None:
            text = f"{p.line()}  xte {p.cross_track_m:+.2f} m"
            self._bar.set_description_str(text, refresh=False)
            self._bar.n = round(100.0 * p.fraction, 1)
            self._bar.refresh()
            return
        due = self._last_line_t is None or t_s - self._last_line_t >= self.every_s
        if due or final or p.segment != self._last_segment:
            print(p.line(), file=self.err, flush=True)
            self._last_line_t = t_s
            self._last_segment = p.segment

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()


async def drive_route(
    client: MccClient,
    points: Sequence[tuple[float, float]],
    options: RunOptions,
    *,
    out: IO[str] | None = None,
    err: IO[str] | None = None,
    clock: Callable[[], float] = time.monotonic,
) -> int:
    """Start auto on the route the robot holds (`points`, as verified) and follow it to its end.

    Returns the exit status of EXIT_CODES. CommandRefused propagates (Set mode 1 refused).
    """
    out = out or sys.stdout
    err = err or sys.stderr
    params = route_params(points, options.status_timeout_s)
    await client.subscribe(SensorId.GUIDANCE, hz=options.status_hz)
    motion = SensorId.DIFFERENTIAL
    try:
        await client.subscribe(motion, hz=options.status_hz)
    except CommandRefused as e:
        if e.code not in (ResponseCode.UNKNOWN_SENSOR, ResponseCode.NOT_SUPPORTED):
            raise
        motion = SensorId.POSE  # a robot without base feedback: the fused speed
        await client.subscribe(motion, hz=options.status_hz)
    run: MissionRun | None = None

    def on_error(code: int) -> None:
        # Errors before auto was accepted (a 0x09 greeting a new connection) are not this run's.
        if run is not None:
            run.system_error(clock(), code)

    client.set_system_error_listener(on_error)
    await client.set_mode(Mode.AUTO)
    run = MissionRun(params, clock())
    bar = options.bar if options.bar is not None else err.isatty()
    printer = _Printer(err, bar, options.line_every_s)
    printer.show(clock(), run.progress())
    stream = client.statuses().__aiter__()
    try:
        ending = await _follow(run, stream, printer, clock)
    except asyncio.CancelledError:
        # Ctrl-C: stop the robot rather than leave it to its link timeout.
        with contextlib.suppress(ConnectionLost, CommandRefused, OSError, TimeoutError):
            await asyncio.wait_for(client.abort(), 2.0)
        printer.close()
        print("interrupted: Abort sent, the robot stops in mode 2", file=err, flush=True)
        raise
    finally:
        client.set_system_error_listener(None)
    printer.show(clock(), run.progress(), final=True)
    printer.close()
    if ending.outcome is Outcome.FINISHED:
        print(ending.message, file=out, flush=True)
    else:
        print(f"altar mcc run: {ending.message}", file=err, flush=True)
    return EXIT_CODES[ending.outcome]


async def _follow(
    run: MissionRun, stream: Any, printer: _Printer, clock: Callable[[], float]
) -> Ending:
    while run.ending is None:
        try:
            item = await asyncio.wait_for(stream.__anext__(), 0.5)
        except TimeoutError:
            run.tick(clock())
            continue
        except StopAsyncIteration:
            run.connection_lost(clock(), "the robot closed the connection")
            break
        now = clock()
        s = item.status
        if isinstance(s, GuidanceStatus):
            run.guidance(
                now, s.mode, s.flags, s.segment_index, s.cross_track_m, s.distance_to_target_m
            )
            if run.ending is None:
                printer.show(now, run.progress())
        elif isinstance(s, DifferentialStatus):
            run.motion(now, s.linear_mps, s.angular_radps)
        elif isinstance(s, PoseStatus) and math.isfinite(s.speed_mps):
            run.motion(now, s.speed_mps, 0.0)
        run.tick(now)
    assert run.ending is not None
    return run.ending
