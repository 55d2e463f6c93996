"""The flight recorder: what happens, encoded once into channels and handed to every sink.

A sink is the MCAP file (`McapSink`) and, with `--foxglove`, the live WebSocket view
(`LiveView`); both get the same JSON bytes. Times: `t_s` is robot time (s); MCAP's integer
`log_time` is `epoch_s + t_s` in ns (wall UTC on the robot, the simulated epoch in `altar sim`),
while every payload keeps its exact float64 robot times for replay.

Nothing is encoded when it happens: each call only queues its (immutable) arguments, and the
queue is encoded in one go just before the file closes its chunk (every 0.5 s), or every cycle
when the live view is on. Encoding then runs warm: called once per event, between the 20 Hz
wake-ups of a robot on a busy machine, the same code ran 3–4× slower (cold caches), which was
most of recording's end-to-end CPU cost (docs/recorder.md, "Cost"). A SIGKILL loses no more
than before: the SDK kept the open chunk in memory anyway.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Sequence
from typing import Any, Protocol

import orjson
from foxglove import Context

from altar.control.chain import ChainOutput
from altar.geo import LocalFrame
from altar.recorder import schemas as ch
from altar.recorder.codec import bits, dumps, plain
from altar.recorder.mcap_sink import Channels
from altar.recorder.schemas import ChannelSpec

log = logging.getLogger(__name__)

#: Position standard deviation (m) reported with a GPS fix, by position mode (protocol numbers).
FIX_SIGMA_M = {3: 0.02, 2: 0.2, 1: 0.5, 0: 2.0}
#: The columns of a /truth/pose row: simulation.md's trajectory CSV.
TRUTH_COLUMNS = ("t", "x", "y", "heading", "v", "omega", "v_left", "v_right", "segment", "mode")
#: `/pose/fix` every this many control cycles (5 Hz at 20 Hz).
POSE_FIX_EVERY = 4
#: Queued calls past which the queue is encoded anyway (no chunk due for a long while, e.g.
#: before the first control cycle): bounds the memory it holds.
MAX_PENDING = 5000
FOXGLOVE_LEVELS = {logging.DEBUG: 1, logging.INFO: 2, logging.WARNING: 3, logging.ERROR: 4}


class Sink(Protocol):
    """A place the recording goes (the MCAP file, the live view), attached to the recorder's
    foxglove-sdk context: messages reach it through the context's channels."""

    def add_metadata(self, name: str, data: dict[str, str]) -> None: ...

    def add_attachment(self, name: str, media_type: str, data: bytes) -> None: ...

    def due(self) -> bool:
        """Wants the queued messages now (a chunk to close, a live client to feed)."""
        ...

    def tick(self) -> None: ...

    def close(self) -> None: ...


def _stamp(t_ns: int) -> dict[str, int]:
    return {"sec": t_ns // 1_000_000_000, "nsec": t_ns % 1_000_000_000}


def _yaw_quaternion(yaw_rad: float) -> dict[str, float]:
    return {"x": 0.0, "y": 0.0, "z": math.sin(yaw_rad / 2.0), "w": math.cos(yaw_rad / 2.0)}


class Recorder:
    """Implements the chain's `ChainListener`; the runtime and simulator call the rest."""

    def __init__(
        self,
        sinks: Sequence[Sink],
        frame: LocalFrame | None = None,
        *,
        epoch_s: float = 0.0,
        source: str = "robot",
        gps_from_chain: bool = False,
        context: Context | None = None,
    ) -> None:
        self.sinks = list(sinks)
        if context is None:  # the context of a sink that made its own, else a new one
            context = next((c for c in (getattr(s, "context", None) for s in sinks) if c), None)
        self.context = context if context is not None else Context()
        own = [
            getattr(s, "channels", None)
            for s in sinks
            if getattr(s, "context", None) is self.context
        ]
        self.channels: Channels = next((c for c in own if c is not None), None) or Channels(
            self.context
        )
        self.frame = frame
        self.epoch_s = epoch_s
        self.source = source
        #: In `altar sim` fixes reach the chain as values: `/gps/fix` is drawn from them.
        self.gps_from_chain = gps_from_chain
        self.seq = 0
        self.counts: dict[str, int] = {}
        self._t_last = 0.0
        self._inputs: list[dict[str, Any]] = []
        self._raw: list[list[Any]] = []
        self._truth: list[tuple[float, ...]] = []
        self._mode: int | None = None
        self._cycles = 0
        self._safety_stop: int | None = None
        #: Calls not yet encoded, in order: (method, arguments).
        self._pending: list[tuple[Callable[..., None], tuple[Any, ...]]] = []

    # --- plumbing -----------------------------------------------------------------------------
    def ns(self, t_s: float) -> int:
        return max(0, round((self.epoch_s + t_s) * 1e9))

    def emit(self, spec: ChannelSpec, t_s: float, message: Any) -> None:
        """One message. orjson encodes dataclasses natively and fast (the control loop's budget
        is tight); it writes non-finite floats as null, so exact values that replay needs
        (chain inputs) go through `codec.plain` first."""
        self.channels.log(spec, self.ns(t_s), orjson.dumps(message))
        self.counts[spec.topic] = self.counts.get(spec.topic, 0) + 1

    def metadata(self, name: str, data: dict[str, Any]) -> None:
        """Configuration as MCAP metadata: each value JSON-encoded (metadata holds strings)."""
        text = {k: v if isinstance(v, str) else dumps(v).decode() for k, v in data.items()}
        for sink in self.sinks:
            sink.add_metadata(name, text)

    def attach(self, name: str, data: bytes, media_type: str = "application/toml") -> None:
        for sink in self.sinks:
            sink.add_attachment(name, media_type, data)

    def tick(self) -> None:
        """Each control cycle: encode the queue when a sink wants it, then let the sinks act."""
        if self._pending and (
            len(self._pending) > MAX_PENDING or any(sink.due() for sink in self.sinks)
        ):
            self.drain()
        for sink in self.sinks:
            sink.tick()

    def later(self, method: Callable[..., None], *args: Any) -> None:
        """Queue any call (its arguments must not change): run in order when drained."""
        self._pending.append((method, args))

    def drain(self) -> None:
        """Encode every queued call, in order (nothing when every sink has stopped)."""
        pending, self._pending = self._pending, []
        if all(getattr(sink, "stopped", None) is not None for sink in self.sinks):
            return  # a full disk and no live view: nobody to encode for
        for method, args in pending:
            method(*args)

    def close(self) -> None:
        self.drain()
        self.flush_batches()
        if self._inputs:
            self._flush_inputs()
        for sink in self.sinks:
            sink.close()

    def _flush_inputs(self) -> None:
        """The step's inputs, exact: orjson encodes their dataclasses natively, but writes a
        non-finite float as null (and refuses numpy scalars), so a message with a null in it,
        or that orjson refuses, goes through `codec.plain` (non-finite floats as strings)."""
        self.seq += 1
        message = {"seq": self.seq, "inputs": self._inputs}
        self._inputs = []
        try:
            data = orjson.dumps(message)
        except TypeError:
            data = b"null"
        if b"null" in data:  # also a None ("t" of a mode change): rare, and exact either way
            data = orjson.dumps(plain(message))
        self.channels.log(ch.CHAIN_INPUT, self.ns(self._t_last), data)
        self.counts[ch.CHAIN_INPUT.topic] = self.counts.get(ch.CHAIN_INPUT.topic, 0) + 1

    def flush_batches(self) -> None:
        """Write what is gathered per cycle: raw device bytes, true-pose rows."""
        items = self._raw
        if items:
            self.emit(ch.RAW, items[0][0], {"t": items[0][0], "items": items})
            self._raw = []
        rows = self._truth
        if rows:
            last = rows[-1]
            self.emit(
                ch.TRUTH,
                last[0],
                {
                    "t": last[0],
                    "x_m": last[1],
                    "y_m": last[2],
                    "heading_rad": last[3],
                    "columns": TRUTH_COLUMNS,
                    "rows": rows,
                },
            )
            self.transform(last[0], "truth", last[1], last[2], last[3])
            self._truth = []

    # --- the chain ----------------------------------------------------------------------------
    def chain_input(self, kind: str, t_s: float | None, payload: dict[str, Any]) -> None:
        """One call on the chain; `payload`'s values may be (frozen) dataclasses, made plain
        when encoded."""
        self._pending.append((self._chain_input, (kind, t_s, payload)))

    def _chain_input(self, kind: str, t_s: float | None, payload: dict[str, Any]) -> None:
        """Inputs are gathered and written as one message per step (fewer, larger messages),
        in the order they were made."""
        if t_s is not None:
            self._t_last = t_s
        self._inputs.append({"kind": kind, "t": t_s, **payload})
        if kind == "step":
            self._flush_inputs()
        if kind == "position" and self.gps_from_chain and self.frame is not None:
            m = plain(payload["m"])
            lat, lon = self.frame.to_latlon(m["x_m"], m["y_m"])
            self._location(
                ch.GPS_FIX, self._t_last, "gps_antenna", lat, lon, int(m["position_mode"])
            )

    def chain_output(self, out: ChainOutput, frame: LocalFrame | None = None) -> None:
        """One control cycle's result (`frame`: the local frame then, else the recorder's)."""
        self._pending.append((self._chain_output, (out, frame or self.frame)))
        self.tick()  # each control cycle: the file closes its chunk when one is due

    def _chain_output(self, out: ChainOutput, frame: LocalFrame | None) -> None:
        self.flush_batches()
        t = out.t_s
        self.emit(
            ch.COMMAND,
            t,
            {
                "t": t,
                "v_mps": out.v_mps,
                "omega_radps": out.omega_radps,
                "v_bits": bits(out.v_mps),
                "omega_bits": bits(out.omega_radps),
                "mode": out.mode,
                "segment": out.segment_index,
                "route_active": out.route_active,
                "route_finished": out.route_finished,
                "diagnostics": out.diagnostics,
            },
        )
        est = out.estimate
        self.emit(ch.ESTIMATE, t, {"kind": type(est).__name__, "estimate": est})
        if est.has_position:
            self.transform(t, "base_link", est.x_m, est.y_m, est.heading_rad)
            # The Map panel needs no 20 Hz; the full-rate pose is on /tf and /estimator/state.
            if frame is not None and self._cycles % POSE_FIX_EVERY == 0:
                lat, lon = frame.to_latlon(est.x_m, est.y_m)
                self._location(ch.POSE_FIX, t, "base_link", lat, lon, None)
        self._cycles += 1
        if out.mode != self._mode:
            self._event(t, "mode", f"mode {out.mode}", {"mode": out.mode})
            self._mode = out.mode
        if out.stop_reason is not None:
            reason = out.stop_reason
            self._event(t, "failsafe", f"stop: {reason.name}", {"code": int(reason)})
        for code in out.alerts:
            text = f"system error 0x{int(code):02x} {code.name}"
            self._event(t, "alert", text, {"code": int(code)})
        if out.route_finished:
            self._event(t, "route", "route finished", {})

    # --- channels -----------------------------------------------------------------------------
    # The public methods queue; the private ones encode (when the queue is drained).
    def event(self, t_s: float, kind: str, text: str, **fields: Any) -> None:
        self._pending.append((self._event, (t_s, kind, text, fields)))

    def _event(self, t_s: float, kind: str, text: str, fields: dict[str, Any]) -> None:
        self.emit(ch.EVENT, t_s, {"t": t_s, "kind": kind, "text": text, **fields})
        level = logging.WARNING if kind in ("failsafe", "alert") else logging.INFO
        self._log(t_s, level, text, "altar.chain")

    def log(self, t_s: float, level: int, message: str, name: str) -> None:
        self._pending.append((self._log, (t_s, level, message, name)))

    def _log(self, t_s: float, level: int, message: str, name: str) -> None:
        self.emit(
            ch.LOG_CH,
            t_s,
            {
                "timestamp": _stamp(self.ns(t_s)),
                "level": FOXGLOVE_LEVELS.get(level, 5 if level > logging.ERROR else 2),
                "message": message,
                "name": name,
                "file": "",
                "line": 0,
            },
        )

    def transform(self, t_s: float, child: str, x_m: float, y_m: float, yaw_rad: float) -> None:
        """map → child: the local frame is east-north-up, the heading CCW from east (ENU yaw)."""
        self.emit(
            ch.TF,
            t_s,
            {
                "timestamp": _stamp(self.ns(t_s)),
                "parent_frame_id": "map",
                "child_frame_id": child,
                "translation": {"x": x_m, "y": y_m, "z": 0.0},
                "rotation": _yaw_quaternion(yaw_rad),
            },
        )

    def _location(
        self,
        spec: ChannelSpec,
        t_s: float,
        frame_id: str,
        lat_deg: float,
        lon_deg: float,
        position_mode: int | None,
    ) -> None:
        sigma = FIX_SIGMA_M.get(position_mode, 0.0) if position_mode is not None else 0.0
        var = sigma * sigma
        self.emit(
            spec,
            t_s,
            {
                "timestamp": _stamp(self.ns(t_s)),
                "frame_id": frame_id,
                "latitude": lat_deg,
                "longitude": lon_deg,
                "altitude": 0.0,
                "position_covariance": [var, 0.0, 0.0, 0.0, var, 0.0, 0.0, 0.0, 0.0],
                # 1: approximated from the fix's mode; 0: unknown (the estimate's centre).
                "position_covariance_type": 1 if sigma else 0,
            },
        )

    def gps_fix(self, t_s: float, lat_deg: float, lon_deg: float, position_mode: int) -> None:
        """The antenna's fix, as received (`/gps/fix`)."""
        args = (ch.GPS_FIX, t_s, "gps_antenna", lat_deg, lon_deg, position_mode)
        self._pending.append((self._location, args))

    def measurement(self, spec: ChannelSpec, t_s: float, message: Any) -> None:
        """A decoded measurement (a frozen dataclass)."""
        self._pending.append((self._measurement, (spec, t_s, message)))

    def _measurement(self, spec: ChannelSpec, t_s: float, message: Any) -> None:
        self.emit(spec, t_s, {"type": type(message).__name__, "value": message})

    def truth(self, row: tuple[float, ...]) -> None:
        """One row of the true trajectory (TRUTH_COLUMNS); written with the next cycle's."""
        self._pending.append((self._truth_row, (row,)))

    def _truth_row(self, row: tuple[float, ...]) -> None:
        self._truth.append(row)

    def raw(self, device: str, t_s: float, direction: str, data: bytes) -> None:
        """Raw bytes of a device ("gps", "compass": NMEA text; "base": PURE telegrams as hex),
        gathered and written once per cycle."""
        self._pending.append((self.raw_now, (device, t_s, direction, data)))

    def raw_now(self, device: str, t_s: float, direction: str, data: bytes) -> None:
        """`raw`, from code that runs when the queue is drained (`later`)."""
        text = data.hex() if device == "base" else data.decode("ascii", "replace")
        self._raw.append([t_s, device, direction, text])

    def mcc_command(self, t_s: float, peer: str, request: Any, response: Any) -> None:
        """An MCC request (frozen packets) and the answer it got, with the peer's identity."""
        self._pending.append((self._mcc_command, (t_s, peer, request, response)))

    def _mcc_command(self, t_s: float, peer: str, request: Any, response: Any) -> None:
        self.emit(
            ch.MCC,
            t_s,
            {
                "t": t_s,
                "peer": peer,
                "request": type(request).__name__,
                "fields": plain(request),
                "response": type(response).__name__,
                "code": int(getattr(response, "code", 0)),
            },
        )
