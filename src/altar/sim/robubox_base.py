"""The robuBOX as a state machine: answers PURE telegrams, runs the watchdog, emits statuses.

Sans-IO: `handle(datagram, addr, now)` and `tick(now)` return the datagrams to send and where.
`robubox_emulator` puts it behind a UDP socket. The wheels are a vehicle model with the World API
(`t`, `set_command` in TRUE units, `advance`, `odometry()` in BASE units): the shared
`altar.sim.world.World` plugs in as is, and `StandaloneVehicle` is a noise-free stand-in built on
`altar.vehicle.dynamics.step`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

from altar.pure import (
    TICK_S,
    Ack,
    Action,
    BatteryPropertiesReply,
    BatteryState,
    BatteryStatus,
    ClientTelegram,
    CommandLimits,
    DescriptionReply,
    DifferentialCommand,
    DifferentialPropertiesReply,
    DifferentialStatus,
    DirectoryEntry,
    DirectoryReply,
    ErrorCode,
    GetProperties,
    IoCardCommand,
    IoCardPropertiesReply,
    IoCardStatus,
    IoType,
    LocalizationFlag,
    LocalizationPropertiesReply,
    LocalizationStatus,
    NotificationReply,
    OtherRequest,
    PureDecodeError,
    QueryDirectory,
    QueryIoCard,
    ReplaceLocalization,
    ServiceId,
    Status,
    StatusLayout,
    Subscribe,
    Subscription,
    TelemeterGeometry,
    TelemeterPropertiesReply,
    TelemeterStatus,
    decode_client,
)
from altar.vehicle import ROBUROC4, VehicleParams, VehicleState, step

Addr = tuple[str, int]
Outgoing = list[tuple[bytes, Addr]]

#: Directory type codes. [M] gives none; IO, telemeter, differential and localization follow
#: [R] (another PURE client); the other three are this project's placeholders.
TYPE_CODES: dict[int, int] = {
    ServiceId.DIRECTORY: 0x0001,
    ServiceId.NOTIFICATION: 0x0002,
    ServiceId.IOCARD: 0x4001,
    ServiceId.TELEMETER: 0x4008,
    ServiceId.BATTERY: 0x4003,
    ServiceId.LOCALIZATION: 0x8002,
    ServiceId.DIFFERENTIAL: 0x4005,
}
SERVICE_NAMES: dict[int, str] = {
    ServiceId.DIRECTORY: "Directory",
    ServiceId.NOTIFICATION: "Notification",
    ServiceId.IOCARD: "IOCard",
    ServiceId.TELEMETER: "Telemeter",
    ServiceId.BATTERY: "Battery",
    ServiceId.LOCALIZATION: "Localization",
    ServiceId.DIFFERENTIAL: "Differential",
}
#: I/O names of [M] §5.5.1, renumbered without the skipped ID 02 (device note §12's reading).
IO_NAMES: dict[int, tuple[str, ...]] = {
    IoType.AI: (
        "Front telemeter voltage",
        "Rear telemeter voltage",
        "Battery voltage",
        "Gamepad LJ left/right",
        "Gamepad LJ down/up",
        "Gamepad RJ left/right",
        "Gamepad RJ down/up",
        "Gamepad LT",
        "Gamepad RT",
    ),
    IoType.AO: (),
    IoType.DI: (
        "Front bumper",
        "Rear bumper",
        *(f"Unused {i}" for i in range(2, 8)),
        "Gamepad A",
        "Gamepad B",
        "Gamepad X",
        "Gamepad Y",
        "Gamepad Back",
        "Gamepad Start",
        "Gamepad D-pad down",
        "Gamepad D-pad left",
        "Gamepad D-pad right",
        "Gamepad D-pad up",
        "Gamepad LJ click",
        "Gamepad RJ click",
        "Gamepad LB",
        "Gamepad RB",
    ),
    IoType.DO: ("Watchdog (reserved)", *(f"Unused {i}" for i in range(1, 8))),
}
_DI_BUTTON_A = 8
_DI_FRONT_BUMPER = 0
_DI_REAR_BUMPER = 1
_AI_BATTERY_V = 2


def default_differential_properties() -> DifferentialPropertiesReply:
    """The Differential properties of the device note §15 (base units), speeds at rest."""
    return DifferentialPropertiesReply(
        0.0, 0.0, 0.0, 0.0, 2.0, -2.0, 5.0, -5.0, 1.63, -2.10, 1.55, -3.88, 0.685
    )


def default_telemeters() -> tuple[TelemeterGeometry, ...]:
    """Front and rear sonars: placeholders (the manual gives no geometry), nothing in range."""
    half = ROBUROC4.length_m / 2.0
    return (
        TelemeterGeometry(half, 0.0, 0.0, 0.5, 0.2, 3.0, 3.0),
        TelemeterGeometry(-half, 0.0, math.pi, 0.5, 0.2, 3.0, 3.0),
    )


@dataclass(frozen=True, slots=True)
class BaseConfig:
    """Everything configurable on the emulated robuBOX."""

    #: true speed = base speed × wheel_factor (worksheet 4.2; the scenario's `wheel_factor`).
    wheel_factor: float = ROBUROC4.wheel_factor
    #: Stop the wheels after this long without a Differential command (udpserver.cfg, s).
    watchdog_s: float = 1.0
    differential: DifferentialPropertiesReply = field(
        default_factory=default_differential_properties
    )
    telemeters: tuple[TelemeterGeometry, ...] = field(default_factory=default_telemeters)
    #: Battery properties (placeholders; the manual gives none): V, A·h, minimum %.
    battery_nominal_v: float = 48.0
    battery_capacity_ah: float = 40.0
    battery_min_pct: int = 20
    battery_start_pct: float = 100.0
    #: Slow drain: about 2.8 h from full to empty.
    battery_drain_pct_per_s: float = 0.01
    layout: StatusLayout = field(default_factory=StatusLayout)
    #: Emulator only (the real base's behaviour is not documented): drop the subscriptions of a
    #: client silent for this long (s), so a world that outlives many killed runtimes does not
    #: stream statuses to their dead ports forever. None: keep them, as the manual reads.
    forget_silent_after_s: float | None = None

    def __post_init__(self) -> None:
        if self.forget_silent_after_s is not None and not self.forget_silent_after_s > 0.0:
            raise ValueError(
                f"BaseConfig.forget_silent_after_s must be > 0, got {self.forget_silent_after_s!r}"
            )
        checks = {
            "wheel_factor": self.wheel_factor > 0.0,
            "watchdog_s": self.watchdog_s > 0.0,
            "battery_start_pct": 0.0 <= self.battery_start_pct <= 100.0,
            "battery_drain_pct_per_s": self.battery_drain_pct_per_s >= 0.0,
            "battery_min_pct": 0 <= self.battery_min_pct <= 100,
        }
        for name, ok in checks.items():
            if not ok or not math.isfinite(float(getattr(self, name))):
                raise ValueError(f"BaseConfig.{name} out of range: {getattr(self, name)!r}")
        CommandLimits.from_properties(self.differential)


class OdometryLike(Protocol):
    @property
    def v_left_base_mps(self) -> float: ...
    @property
    def v_right_base_mps(self) -> float: ...


class VehicleModel(Protocol):
    """The slice of the World API a base needs (`altar.sim.world.World` satisfies it)."""

    @property
    def t(self) -> float: ...
    def set_command(self, v_mps: float, omega_radps: float) -> None: ...
    def advance(self, t_end: float) -> None: ...
    def odometry(self) -> OdometryLike: ...


@dataclass(frozen=True, slots=True)
class WheelOdometry:
    t_s: float
    v_left_base_mps: float
    v_right_base_mps: float


class StandaloneVehicle:
    """The 4.4 vehicle model at 100 Hz with no disturbances, behind the World API."""

    DT_S = 0.01

    def __init__(
        self,
        params: VehicleParams = ROBUROC4,
        state: VehicleState | None = None,
        wheel_factor: float | None = None,
    ) -> None:
        self.params = params
        self.state = state if state is not None else VehicleState()
        self.t = 0.0
        self.wheel_factor = params.wheel_factor if wheel_factor is None else wheel_factor
        self._steps = 0
        self._command = (0.0, 0.0)

    def set_command(self, v_mps: float, omega_radps: float) -> None:
        """Command in TRUE units (m/s, rad/s CCW)."""
        self._command = (v_mps, omega_radps)

    def advance(self, t_end: float) -> None:
        while self.t + self.DT_S * 0.5 <= t_end:
            self.state = step(self.state, self._command, self.DT_S, self.params)
            self._steps += 1
            self.t = self._steps * self.DT_S

    def odometry(self) -> WheelOdometry:
        f = self.wheel_factor
        return WheelOdometry(self.t, self.state.v_left_mps / f, self.state.v_right_mps / f)


@dataclass(slots=True)
class BaseCounters:
    """What the emulated base has seen, for tests and the CLI's summary."""

    requests: int = 0
    commands: int = 0
    malformed: int = 0
    refused: int = 0
    ignored_commands: int = 0  # UDP commands while the gamepad has priority
    watchdog_stops: int = 0
    statuses_sent: int = 0


@dataclass(slots=True)
class _Sub:
    period_cycles: int
    next_due_s: float


class RobuboxBase:
    """One emulated robuBOX. Time `now_s` is seconds since power-on (the tick counter's zero)."""

    def __init__(
        self,
        model: VehicleModel,
        config: BaseConfig | None = None,
        params: VehicleParams = ROBUROC4,
        *,
        advance_model: bool = True,
    ) -> None:
        self.model = model
        self.config = config if config is not None else BaseConfig()
        self.params = params
        #: Emulator switch for the gamepad [A] button: while True, UDP commands are ignored.
        self.gamepad_held = False
        #: Emulator switches for the front and rear bumpers (IOCard DI 0 and 1).
        self.bumpers: tuple[bool, bool] = (False, False)
        #: What the gamepad asks while it has priority (base units: m/s, rad/s).
        self.gamepad_command: tuple[float, float] = (0.0, 0.0)
        self.counters = BaseCounters()
        self.limits = CommandLimits.from_properties(self.config.differential)
        self.digital_outputs: tuple[bool, ...] = (False,) * self.config.layout.n_do
        self._advance_model = advance_model
        self._target = (0.0, 0.0)  # base units, what the wheels are asked for now
        self._current = (0.0, 0.0)  # base units, measured
        self._last_command_s: float | None = None
        self._subs: dict[int, dict[Addr, _Sub]] = {}
        self._pose = (0.0, 0.0, 0.0)  # odometry x, y (base m), heading (rad)
        self._last_tick_s: float | None = None
        self._last_model_t: float | None = model.t
        self._battery_pct = self.config.battery_start_pct
        self._heard: dict[Addr, float] = {}
        self.forgotten_clients = 0

    # --- observation -------------------------------------------------------------------
    @property
    def target(self) -> tuple[float, float]:
        """(TLS m/s, TAS rad/s) in force, base units."""
        return self._target

    @property
    def current(self) -> tuple[float, float]:
        """(CLS m/s, CAS rad/s) measured from the wheels, base units."""
        return self._current

    @property
    def odometry_pose(self) -> tuple[float, float, float]:
        """The base's odometry (x m, y m, heading rad), base units."""
        return self._pose

    @property
    def battery_pct(self) -> float:
        return self._battery_pct

    def subscriptions(self, addr: Addr) -> dict[int, int]:
        """Service → period (10 ms cycles) of the subscriptions held by `addr`."""
        return {s: subs[addr].period_cycles for s, subs in self._subs.items() if addr in subs}

    def set_gamepad(self, held: bool, linear_mps: float = 0.0, angular_radps: float = 0.0) -> None:
        """Hold or release gamepad [A]. Held: the gamepad's (base-unit) command drives. Released:
        the wheels stop until the next UDP command arrives."""
        self.gamepad_held = held
        self.gamepad_command = self.limits.clamp(linear_mps, angular_radps)
        self._set_target(self.gamepad_command if held else (0.0, 0.0))

    def set_battery_pct(self, pct: float) -> None:
        """Emulator switch: the battery's charge now (%); it drains on from there."""
        if not 0.0 <= pct <= 100.0:
            raise ValueError(f"battery charge {pct!r} % is not in [0, 100]")
        self._battery_pct = pct

    def ticks(self, now_s: float) -> int:
        """The 10 ms cycle counter at now_s."""
        return max(0, math.floor(now_s / TICK_S + 1e-6))

    # --- inputs ------------------------------------------------------------------------
    def handle(self, data: bytes, addr: Addr, now_s: float) -> Outgoing:
        """One datagram from `addr`; returns the replies (to the request's source address)."""
        self._heard[addr] = now_s
        try:
            msg = decode_client(data, self.config.layout)
        except PureDecodeError:
            self.counters.malformed += 1
            return self._refuse_malformed(data, addr)
        reply = self._dispatch(msg, addr, now_s)
        return [] if reply is None else [(reply, addr)]

    def tick(self, now_s: float) -> Outgoing:
        """Advance to now_s: wheels, odometry, watchdog, battery; returns the statuses due."""
        if self._advance_model:
            # Step the wheels one 10 ms cycle at a time, reading the encoders after each, as
            # the low-level controller does: the odometry then follows the model exactly.
            while self.model.t + TICK_S / 2.0 <= now_s:
                self.model.advance(self.model.t + TICK_S)
                self._measure_since_last()
        else:
            self._measure_since_last()  # the runtime advances a shared world
        dt = 0.0 if self._last_tick_s is None else max(0.0, now_s - self._last_tick_s)
        self._last_tick_s = now_s
        self._battery_pct = max(0.0, self._battery_pct - self.config.battery_drain_pct_per_s * dt)
        if (
            not self.gamepad_held
            and self._last_command_s is not None
            and now_s - self._last_command_s > self.config.watchdog_s
        ):
            self._last_command_s = None
            if self._target != (0.0, 0.0):  # a stop, not the silence after a zero command
                self.counters.watchdog_stops += 1
                self._set_target((0.0, 0.0))
        self._forget_silent(now_s)
        out: Outgoing = []
        for service, subs in self._subs.items():
            for addr, sub in subs.items():
                if now_s + 1e-9 < sub.next_due_s:
                    continue
                period = sub.period_cycles * TICK_S
                sub.next_due_s += period
                if sub.next_due_s <= now_s:  # fell behind: drop the missed ones
                    sub.next_due_s = now_s + period
                out.append((self._status(service, now_s).encode(), addr))
        self.counters.statuses_sent += len(out)
        return out

    # --- internals ---------------------------------------------------------------------
    def _forget_silent(self, now_s: float) -> None:
        limit = self.config.forget_silent_after_s
        if limit is None:
            return
        silent = [a for a, t in self._heard.items() if now_s - t > limit]
        for addr in silent:
            del self._heard[addr]
            for subs in self._subs.values():
                subs.pop(addr, None)
            self.forgotten_clients += 1

    def _set_target(self, target: tuple[float, float]) -> None:
        self._target = target
        k = self.config.wheel_factor
        self.model.set_command(target[0] * k, target[1] * k)

    def _measure_since_last(self) -> None:
        # Odometry integrates over the model's own time, so it tracks what the wheels did.
        t_model = self.model.t
        dt = 0.0 if self._last_model_t is None else max(0.0, t_model - self._last_model_t)
        self._last_model_t = t_model
        self._measure(dt)

    def _measure(self, dt: float) -> None:
        odo = self.model.odometry()
        vl, vr = odo.v_left_base_mps, odo.v_right_base_mps
        v = (vl + vr) / 2.0
        w = (vr - vl) / (2.0 * self.params.half_track_m)
        # The base integrates its own (under-reading) wheel speeds: trapezoid in speed,
        # midpoint in heading, as the vehicle model integrates the truth.
        v_avg = (v + self._current[0]) / 2.0
        w_avg = (w + self._current[1]) / 2.0
        self._current = (v, w)
        x, y, th = self._pose
        mid = th + w_avg * dt / 2.0
        th = math.remainder(th + w_avg * dt, 2.0 * math.pi)
        self._pose = (x + v_avg * math.cos(mid) * dt, y + v_avg * math.sin(mid) * dt, th)

    def _refuse_malformed(self, data: bytes, addr: Addr) -> Outgoing:
        # A request whose prefix is readable gets "invalid length"; anything else gets silence.
        if len(data) >= 4 and 0x01 <= data[0] <= 0xFE:
            self.counters.refused += 1
            target = int.from_bytes(data[2:4], "little")
            ack = Ack(data[1], target, ErrorCode.INVALID_LENGTH, header=data[0])
            return [(ack.encode(), addr)]
        return []

    def _refuse(self, action: int, target: int, error: int, header: int) -> bytes:
        self.counters.refused += 1
        return Ack(action, target, error, header=header).encode()

    def _dispatch(self, msg: ClientTelegram, addr: Addr, now_s: float) -> bytes | None:
        if isinstance(msg, DifferentialCommand):
            self.counters.commands += 1
            if self.gamepad_held:
                self.counters.ignored_commands += 1
                return None
            self._last_command_s = now_s
            self._set_target(self.limits.clamp(msg.linear_mps, msg.angular_radps))
            return None
        if isinstance(msg, IoCardCommand):
            self.counters.commands += 1
            # DO 0 is the low-level watchdog output: the service cannot drive it.
            self.digital_outputs = (self.digital_outputs[0], *msg.digital_outputs[1:])
            return None
        self.counters.requests += 1
        if isinstance(msg, GetProperties):
            return self._properties(msg, addr)
        if isinstance(msg, QueryDirectory):
            names = [SERVICE_NAMES[s] for s in sorted(SERVICE_NAMES)]
            if msg.list_id >= len(names):
                return self._refuse(Action.QUERY, 0, ErrorCode.INVALID_DATA, msg.header)
            return DescriptionReply(0, names[msg.list_id], msg.header).encode()
        if isinstance(msg, QueryIoCard):
            table = IO_NAMES.get(msg.io_type, ())
            if not 0 <= msg.index < len(table):
                return self._refuse(Action.QUERY, 2, ErrorCode.INVALID_DATA, msg.header)
            return DescriptionReply(ServiceId.IOCARD, table[msg.index], msg.header).encode()
        if isinstance(msg, Subscribe):
            return self._subscribe(msg, addr, now_s)
        if isinstance(msg, ReplaceLocalization):
            self._pose = (msg.x_m, msg.y_m, math.remainder(msg.heading_rad, 2.0 * math.pi))
            return None  # the manual documents no reply
        return self._other(msg)

    def _other(self, msg: OtherRequest) -> bytes:
        if msg.action not in (0, 1, 2, 3, 4, 5, 6):
            error = ErrorCode.UNKNOWN_ACTION
        elif msg.target not in SERVICE_NAMES:
            error = ErrorCode.NO_SUCH_TARGET
        else:
            error = ErrorCode.ACTION_NOT_SUPPORTED
        return self._refuse(msg.action, msg.target, error, msg.header)

    def _subscribe(self, msg: Subscribe, addr: Addr, now_s: float) -> bytes:
        s = msg.service
        if s not in SERVICE_NAMES:
            return self._refuse(Action.INSERT, 1, ErrorCode.NO_SUCH_TARGET, msg.header)
        if s in (ServiceId.DIRECTORY, ServiceId.NOTIFICATION):
            # [M]: subscribing to the Directory "returns an error telegram as acknowledge".
            return self._refuse(Action.INSERT, 1, ErrorCode.ACTION_NOT_SUPPORTED, msg.header)
        subs = self._subs.setdefault(s, {})
        if msg.period_cycles == 0:  # undocumented on the real base; here it cancels
            subs.pop(addr, None)
        else:
            # The first status goes out at the next tick, then one every period.
            subs[addr] = _Sub(msg.period_cycles, now_s)
        return Ack(Action.INSERT, 1, ErrorCode.OK, header=msg.header).encode()

    def _properties(self, msg: GetProperties, addr: Addr) -> bytes:
        h, s, c = msg.header, msg.service, self.config
        if s == ServiceId.DIRECTORY:
            entries = tuple(DirectoryEntry(TYPE_CODES[i], i) for i in sorted(TYPE_CODES))
            return DirectoryReply(entries, h).encode()
        if s == ServiceId.NOTIFICATION:
            subs = self.subscriptions(addr)
            rows = tuple(Subscription(k, p) for k, p in sorted(subs.items()))
            return NotificationReply(rows, h).encode()
        if s == ServiceId.IOCARD:
            lay = c.layout
            return IoCardPropertiesReply(lay.n_ai, lay.n_ao, lay.n_di, lay.n_do, h).encode()
        if s == ServiceId.TELEMETER:
            return TelemeterPropertiesReply(c.telemeters, h).encode()
        if s == ServiceId.BATTERY:
            return BatteryPropertiesReply(
                c.battery_nominal_v, c.battery_capacity_ah, c.battery_min_pct, h
            ).encode()
        if s == ServiceId.LOCALIZATION:
            return LocalizationPropertiesReply(
                0.0, 0.0, 0.0, LocalizationFlag.PROPRIOCEPTIVE_INPUT, h
            ).encode()
        if s == ServiceId.DIFFERENTIAL:
            d = c.differential
            props = DifferentialPropertiesReply(
                *self._target,
                *self._current,
                d.max_linear_mps,
                d.min_linear_mps,
                d.max_angular_radps,
                d.min_angular_radps,
                d.max_linear_accel_mps2,
                d.min_linear_accel_mps2,
                d.max_angular_accel_radps2,
                d.min_angular_accel_radps2,
                d.width_m,
                h,
            )
            return props.encode()
        return self._refuse(Action.GET, s, ErrorCode.NO_SUCH_TARGET, h)

    def _status(self, service: int, now_s: float) -> Status:
        ticks = self.ticks(now_s)
        builders: dict[int, Callable[[int], Status]] = {
            ServiceId.DIFFERENTIAL: self._differential_status,
            ServiceId.LOCALIZATION: self._localization_status,
            ServiceId.BATTERY: self._battery_status,
            ServiceId.IOCARD: self._iocard_status,
            ServiceId.TELEMETER: self._telemeter_status,
        }
        return builders[service](ticks)

    def _differential_status(self, ticks: int) -> Status:
        (tls, tas), (cls, cas) = self._target, self._current
        return DifferentialStatus(ticks, tls, cls, tas, cas)

    def _localization_status(self, ticks: int) -> Status:
        x, y, th = self._pose
        return LocalizationStatus(ticks, x, y, th, LocalizationFlag.PROPRIOCEPTIVE_INPUT)

    def _battery_status(self, ticks: int) -> Status:
        pct = self._battery_pct
        state = BatteryState.OK if pct >= self.config.battery_min_pct else BatteryState.CRITICAL
        return BatteryStatus(ticks, state, min(100, math.floor(pct + 0.5)))

    def _iocard_status(self, ticks: int) -> Status:
        lay = self.config.layout
        ai = [0.0] * lay.n_ai
        if lay.n_ai > _AI_BATTERY_V:
            # Placeholder discharge curve: 44 V empty to 52 V full.
            ai[_AI_BATTERY_V] = 44.0 + 8.0 * self._battery_pct / 100.0
        di = [False] * lay.n_di
        if lay.n_di > _DI_BUTTON_A:
            di[_DI_BUTTON_A] = self.gamepad_held
        if lay.n_di > _DI_REAR_BUMPER:
            di[_DI_FRONT_BUMPER] = self.bumpers[0]
            di[_DI_REAR_BUMPER] = self.bumpers[1]
        return IoCardStatus(ticks, tuple(ai), tuple(di))

    def _telemeter_status(self, ticks: int) -> Status:
        ranges = tuple(t.range_m for t in self.config.telemeters)
        n = self.config.layout.n_telemeters
        return TelemeterStatus(ticks, (ranges + (0.0,) * n)[:n])
