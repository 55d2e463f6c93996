"""`altar robot --record`: the flight recorder attached to a running onboard runtime.

It taps, without the nodes knowing: the chain (every input and output, `RecordingChain`), the
bus topics (decoded measurements, base statuses, system errors, modes), the drivers' raw bytes
(NMEA lines, PURE telegrams both ways), the MCC server's requests with the peer's identity,
and the runtime's log. A recorder that stops (full disk)
sends system error 0x0B to every MCC and the robot drives on.
"""

from __future__ import annotations

import logging
import os
import re
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from foxglove import Context

from altar.control.chain import ChainOutput
from altar.protocol.codes import SystemErrorCode
from altar.recorder import schemas as ch
from altar.recorder.chain_tap import RecordingChain, chain_description
from altar.recorder.codec import plain
from altar.recorder.mcap_sink import McapSink, Opener, Rotation
from altar.recorder.recorder import Recorder, Sink
from altar.runtime.runtime import Runtime
from altar.runtime.topics import ControlMode, GpsPosition, Roc4Battery, Roc4IoCard, SystemError

log = logging.getLogger(__name__)

_SECRET = re.compile(
    r"""(?im)\b([\w-]*(?:password|passwd|secret|token|private_key|api_key)[\w-]*)\s*=\s*"""
    r"""("(?:[^"\\\n]|\\.)*"|'[^'\n]*'|[^,}\s#]+)"""
)
STRIPPED = '"<stripped>"'


def strip_secrets(toml_text: str) -> str:
    """robot.toml with every password, secret, token or private key value replaced."""
    return _SECRET.sub(lambda m: f"{m.group(1)} = {STRIPPED}", toml_text)


def _plain_without_secrets(value: Any) -> Any:
    data = plain(value)
    if isinstance(data, dict):
        return {
            k: STRIPPED if _SECRET.fullmatch(f"{k}=x") else _plain_without_secrets(v)
            for k, v in data.items()
        }
    return data


class RecorderLogHandler(logging.Handler):
    """The runtime's log records (what its loggers let through) on `/log`."""

    def __init__(self, recorder: Recorder, clock: Callable[[], float]) -> None:
        super().__init__(logging.DEBUG)
        self.recorder = recorder
        self.clock = clock

    def emit(self, record: logging.LogRecord) -> None:
        if record.name.startswith("altar.recorder"):
            return  # the recorder's own complaints would write into a failing file
        try:
            self.recorder.log(self.clock(), record.levelno, record.getMessage(), record.name)
        except Exception:  # a log handler must never break the code that logs
            self.handleError(record)


class LineSplitter:
    """Raw chunks → NMEA lines, each stamped with the arrival of the chunk that ended it."""

    def __init__(self, recorder: Recorder, device: str) -> None:
        self.recorder = recorder
        self.device = device
        self._partial = b""

    def __call__(self, t_s: float, direction: str, data: bytes) -> None:
        """The driver's tap: only queued (split when the recorder encodes)."""
        self.recorder.later(self._split, t_s, direction, data)

    def _split(self, t_s: float, direction: str, data: bytes) -> None:
        raw = self.recorder.raw_now
        if direction != "rx":
            raw(self.device, t_s, direction, data)
            return
        buf = self._partial + data
        *lines, self._partial = buf.split(b"\n")
        for line in lines:
            raw(self.device, t_s, direction, line + b"\n")
        if len(self._partial) > 4096:  # no newline from a confused device: keep it bounded
            raw(self.device, t_s, direction, self._partial)
            self._partial = b""


class RobotRecorder:
    """Attach with `RobotRecorder(recorder, runtime)` before the runtime runs; `close()` after."""

    def __init__(
        self,
        recorder: Recorder,
        runtime: Runtime,
        *,
        config_text: str | None = None,
        source: str = "robot",
        extra_metadata: dict[str, Any] | None = None,
    ) -> None:
        self.recorder = recorder
        self.runtime = runtime
        self.stopped: str | None = None
        clock = runtime.clock.now
        self._clock = clock
        # MCAP log times: wall UTC now, carried along the robot clock.
        recorder.epoch_s = time.time() - clock()
        rt = runtime.config
        recorder.metadata(
            "altar.run",
            {
                "source": source,
                "pid": os.getpid(),
                "started_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
                "time_scale": runtime.clock.time_scale,
                "origin": list(rt.planner.origin) if rt.planner.origin else None,
                **(extra_metadata or {}),
            },
        )
        chain = runtime.controller.chain
        recorder.metadata(
            "altar.chain", chain_description(chain, rt.controller, rt.vehicle, rt.antenna_m)
        )
        recorder.metadata("altar.runtime", {"config": _plain_without_secrets(rt)})
        if config_text is not None:
            recorder.attach("robot.toml", strip_secrets(config_text).encode())
        cal = rt.calibration_path
        if cal is not None and cal.is_file():
            recorder.attach("calibration.toml", cal.read_bytes())
        runtime.controller.chain = RecordingChain.adopt(chain, self)
        t = runtime.topics
        # The decoded GPS, compass and odometry measurements are on /chain/input, as the chain
        # got them, and their bytes on /raw/*: only the fix's lat/lon and the base's slow
        # statuses are added here (each message costs the control loop).
        t.gps_position.subscribe(self._on_gps)
        t.battery.subscribe(self._on_base_status)
        t.iocard.subscribe(self._on_base_status)
        t.system_error.subscribe(self._on_system_error)
        t.control_mode.subscribe(self._on_mode)
        self._log_handler = RecorderLogHandler(recorder, clock)
        logging.getLogger("altar").addHandler(self._log_handler)
        self._server_tapped = False
        self._last_status: dict[str, tuple[object, ...]] = {}
        self.file_sink: McapSink | None = None
        self._closed = False
        runtime.robot.recorder = self  # Diagnostics flags bit1 reads `recording`

    @property
    def sinks_paths(self) -> list[Path]:
        """The files written so far (several once rotated)."""
        return list(self.file_sink.paths) if self.file_sink is not None else []

    @property
    def recording(self) -> bool:
        """Writing a file (the Diagnostics status's flags bit1): a file sink, not stopped (full
        disk) and not closed. A live view alone records nothing."""
        return self.file_sink is not None and self.stopped is None and not self._closed

    # --- taps ---------------------------------------------------------------------------------
    def tap_gps(self, driver: Any) -> None:
        driver.raw_tap = LineSplitter(self.recorder, "gps")

    def tap_compass(self, driver: Any) -> None:
        driver.raw_tap = LineSplitter(self.recorder, "compass")

    def tap_base(self, driver: Any) -> None:
        rec = self.recorder
        driver.raw_tap = lambda t, d, data: rec.raw("base", t, d, data)

    def truth(
        self,
        t_s: float,
        x_m: float,
        y_m: float,
        heading_rad: float,
        *,
        v: float,
        omega: float,
        v_left: float,
        v_right: float,
        segment: int,
        mode: int,
    ) -> None:
        """The simulated world's true pose, each dynamics step (simulation.md's columns)."""
        self.recorder.truth((t_s, x_m, y_m, heading_rad, v, omega, v_left, v_right, segment, mode))

    # --- ChainListener ------------------------------------------------------------------------
    def chain_input(self, kind: str, t_s: float | None, payload: dict[str, Any]) -> None:
        self.recorder.chain_input(kind, t_s, payload)

    def chain_output(self, out: ChainOutput) -> None:
        # The frame can appear with the first waypoint (no configured origin) or go on a clear.
        self.recorder.frame = self.runtime.planner.frame
        self.recorder.chain_output(out)
        if not self._server_tapped:
            self.tap_server()

    def tap_server(self) -> None:
        """Record the MCC server's requests (call right after it starts; the control cycle
        also checks, for launchers that do not)."""
        server = self.runtime.server
        if server is not None and not self._server_tapped:
            self._server_tapped = True
            server.request_tap = self._on_request

    # --- topics -------------------------------------------------------------------------------
    def _on_gps(self, m: GpsPosition) -> None:
        self.recorder.gps_fix(m.t_rx_s, m.lat_deg, m.lon_deg, m.position_mode)

    def _on_base_status(self, m: Roc4Battery | Roc4IoCard) -> None:
        # Only changes: the base repeats its battery and IO card statuses many times a second.
        key = type(m).__name__
        value = (
            (m.state, m.remaining_pct)
            if isinstance(m, Roc4Battery)
            else (m.front_bumper, m.rear_bumper, m.gamepad_a)
        )
        if self._last_status.get(key) != value:
            self._last_status[key] = value
            self.recorder.measurement(ch.MEAS_BASE, m.t_s, m)

    def _on_system_error(self, m: SystemError) -> None:
        code = int(m.code)
        self.recorder.event(m.t_s, "system_error", f"system error 0x{code:02x}", code=code)

    def _on_mode(self, m: ControlMode) -> None:
        self.recorder.event(self._clock(), "mode_request", f"mode {m.mode}", mode=m.mode)

    def _on_request(self, peer: str, request: Any, response: Any) -> None:
        self.recorder.mcc_command(self._clock(), peer, request, response)

    # --- lifecycle ----------------------------------------------------------------------------
    def sink_stopped(self, reason: str) -> None:
        """A sink gave up (disk full): tell every MCC, keep the robot going."""
        if self.stopped is not None:
            return
        self.stopped = reason
        log.error("flight recorder stopped: %s; the robot keeps working", reason)
        server = self.runtime.server
        if server is not None:
            server.broadcast_error(SystemErrorCode.RECORDER_STOPPED)

    def close(self) -> None:
        self._closed = True
        logging.getLogger("altar").removeHandler(self._log_handler)
        if self.runtime.server is not None:
            self.runtime.server.request_tap = None
        self.recorder.close()


def default_log_name() -> str:
    """`<UTC basic>Z-<pid>.mcap`, e.g. 20261216T143000Z-4242.mcap."""
    return time.strftime("%Y%m%dT%H%M%SZ", time.gmtime()) + f"-{os.getpid()}.mcap"


def unique_log_name(directory: Path) -> str:
    """`default_log_name()`, with -1, -2… added when a rotation lands in the same second."""
    name = default_log_name()
    stem = name.removesuffix(".mcap")
    n = 0
    while (directory / name).exists():
        n += 1
        name = f"{stem}-{n}.mcap"
    return name


@dataclass(frozen=True, slots=True)
class RecordOptions:
    """Where and how `altar robot` records (None path: into `directory`, rotated)."""

    path: Path | None = None
    directory: Path | None = None
    max_mb: float | None = None
    keep: int | None = None
    foxglove: tuple[str, int] | None = None
    config_text: str | None = None
    #: How files are opened (fault injection in tests: a disk that fills up).
    opener: Opener | None = None

    def __post_init__(self) -> None:
        if self.path is None and self.directory is None and self.foxglove is None:
            raise ValueError("RecordOptions: a path, a directory or a live view is needed")
        if self.max_mb is not None and not self.max_mb > 0:
            raise ValueError(f"--record-max-mb {self.max_mb!r} must be > 0")
        if self.keep is not None and self.keep < 1:
            raise ValueError(f"--record-keep {self.keep!r} must be ≥ 1")


def open_robot_recorder(
    runtime: Runtime, options: RecordOptions, *, source: str = "robot", scenario: Any = None
) -> RobotRecorder:
    """The sinks the options ask for, the recorder, attached to `runtime` (not yet running)."""
    holder: list[RobotRecorder] = []

    def stopped(reason: str) -> None:
        if holder:
            holder[0].sink_stopped(reason)

    sinks: list[Sink] = []
    file_sink: McapSink | None = None
    context = Context()  # one Channel.log feeds the file and the live view
    # The live view first: it can refuse (port taken) before any file is created.
    if options.foxglove is not None:
        from altar.recorder.live import LiveView

        sinks.append(LiveView(*options.foxglove, context=context))
    if options.path is not None or options.directory is not None:
        if options.directory is not None:
            directory = options.directory
            path = options.path or directory / unique_log_name(directory)
        else:
            assert options.path is not None
            path, directory = options.path, options.path.parent
        rotation = None
        if options.max_mb is not None:
            rotation = Rotation(
                directory,
                lambda: unique_log_name(directory),
                int(options.max_mb * 1e6),
                options.keep,
            )
        file_sink = McapSink(
            path,
            context=context,
            rotation=rotation,
            on_stop=stopped,
            profile=f"altar-{source}",
            opener=options.opener,
        )
        sinks.append(file_sink)
    planner = runtime.planner
    frame = planner.frame
    recorder = Recorder(sinks, frame, source=source, context=context)
    robot = RobotRecorder(recorder, runtime, config_text=options.config_text, source=source)
    if scenario is not None:  # the simulated robot's world
        recorder.metadata("altar.scenario", {"scenario": plain(scenario)})
        src = Path(getattr(scenario, "source", ""))
        if src.is_file():
            recorder.attach(f"scenario/{src.name}", src.read_bytes())
    robot.file_sink = file_sink
    holder.append(robot)
    if file_sink is not None and file_sink.stopped is not None:  # could not even open the file
        robot.sink_stopped(file_sink.stopped)
    return robot
