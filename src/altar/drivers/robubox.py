"""asyncio UDP driver for the RobuROC4's robuBOX (PURE protocol, device note roburoc4-pure-udp).

At `start()` it reads the Directory and the properties of Differential, Localization and Battery
(limits, initial pose, capacity), subscribes the three statuses at the configured periods and
checks the subscriptions on the Notification service. Then it

- sends every `set_command(v, ω)` (true units) at once, ÷ wheel factor and clamped to the limits
  the base reported, and re-sends the last one every `command_period_s` (≤ 0.5 s) so the base's
  1 s watchdog never fires while driving;
- publishes each status to its listeners, converted to true units and stamped with the injected
  clock: `DifferentialSample`, `LocalizationSample`, `BatterySample`;
- reports `FeedbackLost` when no Differential status arrived for `feedback_timeout_s`, and
  `FeedbackRestored` when one arrives again;
- while the feedback is lost, reads the Directory and the properties again and re-subscribes every
  `rehandshake_period_s`: a base that rebooted has forgotten the subscriptions (device note: they
  may not survive a controller reboot), and its limits may have changed;
- counts and drops malformed, unexpected or foreign datagrams; none of them is fatal;
- sends a zero command on `stop()`.

Time: decisions (re-send, feedback loss) use the injected `clock` (seconds, any origin); the
housekeeping loop wakes every `tick_s` of wall time to look at it, so a scaled clock works.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import math
import socket
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from altar.pure import (
    Ack,
    Action,
    BatteryPropertiesReply,
    BatteryState,
    BatteryStatus,
    CommandLimits,
    DescriptionReply,
    DifferentialCommand,
    DifferentialPropertiesReply,
    DifferentialStatus,
    DirectoryReply,
    GetProperties,
    IoCardPropertiesReply,
    IoCardStatus,
    LocalizationPropertiesReply,
    LocalizationStatus,
    NotificationReply,
    OdometryPose,
    PureDecodeError,
    ReplaceLocalization,
    ServerTelegram,
    ServiceId,
    StatusLayout,
    Subscribe,
    TelemeterPropertiesReply,
    command_from_true,
    decode_server,
    rescale_odometry,
    ticks_to_s,
)
from altar.vehicle import ROBUROC4

log = logging.getLogger(__name__)

Addr = tuple[str, int]
_MAX_GAP_S = 0.5  # the bound on the command re-send period while driving
# An odometry step between two Localization statuses larger than this many times the largest
# the base's limits allow is a replaced or reset pose, not motion.
_JUMP_MARGIN = 10.0
#: The gamepad's [A] button on the IOCard (device note §12: index 8 by the off-by-one reading).
_DI_BUTTON_A = 8


class RobuboxError(RuntimeError):
    """The base did not answer, refused a request, or reported something unusable."""


def _period_cycles(name: str, period_s: float) -> int:
    cycles = round(period_s / 0.01)
    if not 1 <= cycles <= 255 or abs(cycles * 0.01 - period_s) > 1e-6:
        raise ValueError(
            f"RobuboxConfig.{name} must be a multiple of 10 ms in 10–2550 ms, got {period_s!r} s"
        )
    return cycles


@dataclass(frozen=True, slots=True)
class RobuboxConfig:
    """Where the base is, how often statuses come, and the driver's timing (seconds)."""

    host: str = "192.168.0.2"
    port: int = 60000
    #: Local bind address (port 0: the OS picks one; the base answers to it).
    local_host: str = "0.0.0.0"
    local_port: int = 0
    #: true speed = base speed × wheel_factor (worksheet 4.2's ASETA robot: 1.3).
    wheel_factor: float = ROBUROC4.wheel_factor
    differential_period_s: float = 0.05
    localization_period_s: float = 0.05
    battery_period_s: float = 2.0
    #: IOCard (bumpers, gamepad buttons) every this long; None = not subscribed.
    iocard_period_s: float | None = 0.05
    #: Re-send the last command when none was sent for this long (at most 0.5 s).
    command_period_s: float = 0.1
    #: No Differential status for this long = feedback lost.
    feedback_timeout_s: float = 0.5
    request_timeout_s: float = 0.25
    request_attempts: int = 4
    #: While the feedback is lost, try the start-up handshake again this often (wall s).
    rehandshake_period_s: float = 1.0
    tick_s: float = 0.01
    header: int = 0x01
    shutdown_zero_repeats: int = 3

    def __post_init__(self) -> None:
        for name in ("differential_period_s", "localization_period_s", "battery_period_s"):
            _period_cycles(name, getattr(self, name))
        if self.iocard_period_s is not None:
            _period_cycles("iocard_period_s", self.iocard_period_s)
        if not (math.isfinite(self.wheel_factor) and self.wheel_factor > 0.0):
            raise ValueError(f"RobuboxConfig.wheel_factor must be > 0, got {self.wheel_factor!r}")
        if not 0.0 < self.command_period_s <= _MAX_GAP_S:
            raise ValueError(
                f"RobuboxConfig.command_period_s must be in (0, {_MAX_GAP_S}] s, "
                f"got {self.command_period_s!r}"
            )
        if not self.feedback_timeout_s > self.differential_period_s:
            raise ValueError(
                f"RobuboxConfig.feedback_timeout_s ({self.feedback_timeout_s!r} s) must exceed "
                f"the Differential period ({self.differential_period_s!r} s)"
            )
        for name in ("request_timeout_s", "tick_s", "rehandshake_period_s"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"RobuboxConfig.{name} must be > 0, got {getattr(self, name)!r}")
        if self.request_attempts < 1 or self.shutdown_zero_repeats < 1:
            raise ValueError("RobuboxConfig.request_attempts and shutdown_zero_repeats must be ≥ 1")
        if not 0x01 <= self.header <= 0xFE:
            raise ValueError(f"RobuboxConfig.header must be 0x01..0xFE, got {self.header!r}")


# --- what the driver publishes --------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class DifferentialSample:
    """Target and measured speeds in TRUE units (base × wheel factor); `t_s` on the driver's
    clock at reception, `base_time_s` the base's own timestamp (s since its power-on)."""

    t_s: float
    base_time_s: float
    target_v_mps: float
    target_omega_radps: float
    v_mps: float
    omega_radps: float
    raw: DifferentialStatus = field(repr=False)


@dataclass(frozen=True, slots=True)
class LocalizationSample:
    """The base's odometry. `x_m, y_m, heading_rad`: rescaled to TRUE units increment by
    increment (`rescale_odometry`), in the base's odometry frame; `raw` keeps the base units."""

    t_s: float
    base_time_s: float
    x_m: float
    y_m: float
    heading_rad: float
    valid: bool
    flags: int
    raw: LocalizationStatus = field(repr=False)


@dataclass(frozen=True, slots=True)
class BatterySample:
    t_s: float
    base_time_s: float
    state: BatteryState
    remaining_pct: int
    raw: BatteryStatus = field(repr=False)

    @property
    def critical(self) -> bool:
        return self.state == BatteryState.CRITICAL


@dataclass(frozen=True, slots=True)
class IoCardSample:
    """The IOCard's safety inputs (device note §12): bumpers DI 0/1, gamepad [A] DI 8."""

    t_s: float
    base_time_s: float
    front_bumper: bool
    rear_bumper: bool
    gamepad_a: bool
    raw: IoCardStatus = field(repr=False)


@dataclass(frozen=True, slots=True)
class FeedbackLost:
    """No Differential status for `silent_s` (≥ the timeout) at `t_s`."""

    t_s: float
    silent_s: float


@dataclass(frozen=True, slots=True)
class FeedbackRestored:
    """A Differential status arrived at `t_s` after `silent_s` of silence."""

    t_s: float
    silent_s: float


BaseEvent = (
    DifferentialSample
    | LocalizationSample
    | BatterySample
    | IoCardSample
    | FeedbackLost
    | FeedbackRestored
)
Listener = Callable[[BaseEvent], None]


@dataclass(frozen=True, slots=True)
class BaseInfo:
    """What the base told the driver at start."""

    services: tuple[int, ...]
    limits: CommandLimits  # base units
    max_linear_true_mps: float
    max_angular_true_radps: float
    differential: DifferentialPropertiesReply
    localization: LocalizationPropertiesReply
    battery: BatteryPropertiesReply
    subscriptions: dict[int, int]  # service → period in 10 ms cycles, as the base lists them


@dataclass(slots=True)
class DriverStats:
    """Counters for diagnostics; nothing here is ever fatal."""

    datagrams: int = 0
    malformed: int = 0  # failed to decode
    unexpected: int = 0  # decoded, but nothing was waiting for it
    foreign: int = 0  # from an address that is not the base
    statuses: int = 0
    commands_sent: int = 0
    request_retries: int = 0
    feedback_losses: int = 0
    socket_errors: int = 0
    listener_errors: int = 0
    #: Handshakes done again while the feedback was lost, and how many of them the base answered.
    rehandshakes: int = 0
    rehandshakes_ok: int = 0


_PROPERTIES = (
    DirectoryReply,
    NotificationReply,
    IoCardPropertiesReply,
    TelemeterPropertiesReply,
    BatteryPropertiesReply,
    LocalizationPropertiesReply,
    DifferentialPropertiesReply,
)


def _reply_key(msg: ServerTelegram) -> tuple[int, int] | None:
    """(action, target) of the request a reply answers; None for what answers nothing."""
    if isinstance(msg, Ack):
        return msg.action, msg.target
    if isinstance(msg, DescriptionReply):
        return Action.QUERY, msg.target
    if isinstance(msg, _PROPERTIES):
        return Action.GET, msg.SERVICE
    return None


class _Protocol(asyncio.DatagramProtocol):
    def __init__(self, owner: RobuboxDriver) -> None:
        self._owner = owner

    def datagram_received(self, data: bytes, addr: tuple[Any, ...]) -> None:
        self._owner._received(data, (str(addr[0]), int(addr[1])))

    def error_received(self, exc: Exception) -> None:
        self._owner.stats.socket_errors += 1
        log.debug("robubox: socket error %s", exc)


class RobuboxDriver:
    """One robuBOX over UDP. Use `await start()`, `set_command()`, `await stop()`, or
    `async with RobuboxDriver(...)`."""

    def __init__(
        self, config: RobuboxConfig | None = None, clock: Callable[[], float] | None = None
    ) -> None:
        self.config = config if config is not None else RobuboxConfig()
        self._clock = clock
        self.stats = DriverStats()
        self.info: BaseInfo | None = None
        self.differential: DifferentialSample | None = None
        self.localization: LocalizationSample | None = None
        self.battery: BatterySample | None = None
        self._listeners: list[Listener] = []
        #: The flight recorder's hook: (time, "rx" or "tx", datagram) for every telegram.
        self.raw_tap: Callable[[float, str, bytes], None] | None = None
        self._transport: asyncio.DatagramTransport | None = None
        self._base: Addr | None = None
        self._pending: dict[tuple[int, int], asyncio.Future[ServerTelegram]] = {}
        self._lock = asyncio.Lock()
        self._task: asyncio.Task[None] | None = None
        self._command = DifferentialCommand(0.0, 0.0)
        self._last_sent_s = -math.inf
        self._last_feedback_s = 0.0
        self._feedback_lost = False
        self._odo_prev: OdometryPose | None = None
        self._odo_true: OdometryPose | None = None
        self._subscribed: set[int] = set()
        self._limits = CommandLimits()
        self._layout = StatusLayout()
        self.iocard: IoCardSample | None = None
        self._jump_m = math.inf
        self._jump_rad = math.inf
        self._rehandshake: asyncio.Task[None] | None = None
        self._last_rehandshake_wall = -math.inf

    # --- public API --------------------------------------------------------------------
    def add_listener(self, listener: Listener) -> None:
        """Call `listener(event)` for every published sample and feedback event."""
        self._listeners.append(listener)

    def now(self) -> float:
        return self._clock() if self._clock is not None else asyncio.get_running_loop().time()

    @property
    def feedback_ok(self) -> bool:
        return self._task is not None and not self._feedback_lost

    @property
    def command_true(self) -> tuple[float, float]:
        """The command in force, after clamping, in TRUE units (m/s, rad/s)."""
        k = self.config.wheel_factor
        return self._command.linear_mps * k, self._command.angular_radps * k

    @property
    def local_address(self) -> Addr:
        if self._transport is None:
            raise RuntimeError("RobuboxDriver is not started")
        host, port = self._transport.get_extra_info("sockname")[:2]
        return str(host), int(port)

    async def start(self) -> BaseInfo:
        """Open the socket, read directory and properties, subscribe; raises RobuboxError."""
        cfg = self.config
        loop = asyncio.get_running_loop()
        infos = await loop.getaddrinfo(
            cfg.host, cfg.port, family=socket.AF_INET, type=socket.SOCK_DGRAM
        )
        if not infos:
            raise RobuboxError(f"cannot resolve robuBOX host {cfg.host!r}")
        ip, port = infos[0][4][:2]
        self._base = (str(ip), int(port))
        transport, _ = await loop.create_datagram_endpoint(
            lambda: _Protocol(self),
            local_addr=(cfg.local_host, cfg.local_port),
            family=socket.AF_INET,
        )
        self._transport = transport
        try:
            self.info = await self._handshake()
        except BaseException:
            transport.close()
            self._transport = None
            raise
        self._last_feedback_s = self.now()
        self._send_command(self._command)
        self._task = asyncio.create_task(self._housekeeping(), name="robubox-driver")
        return self.info

    def set_command(self, v_mps: float, omega_radps: float) -> tuple[float, float]:
        """Drive at true (v m/s, ω rad/s CCW): sent now, re-sent until replaced.

        Returns the command actually sent, in true units, after clamping to the base's limits.
        """
        if self._task is None:
            raise RuntimeError("RobuboxDriver.set_command before start()")
        self._command = command_from_true(
            v_mps, omega_radps, self.config.wheel_factor, self._limits
        )
        self._send_command(self._command)
        return self.command_true

    def replace_localization(self, x_base_m: float, y_base_m: float, heading_rad: float) -> None:
        """Overwrite the base's odometry pose (its own frame and units); re-anchors the
        rescaled odometry at the next Localization status."""
        if self._transport is None or self._base is None:
            raise RuntimeError("RobuboxDriver.replace_localization before start()")
        msg = ReplaceLocalization(x_base_m, y_base_m, heading_rad, header=self.config.header)
        self._sendto(msg.encode())
        self._odo_prev = None
        self._odo_true = None

    async def stop(self) -> None:
        """Stop the vehicle (zero command, sent a few times) and close the socket."""
        if self._rehandshake is not None:
            self._rehandshake.cancel()
            with contextlib.suppress(asyncio.CancelledError, RobuboxError):
                await self._rehandshake
            self._rehandshake = None
        if self._task is not None:
            self._task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._task
            self._task = None
        if self._transport is not None:
            self._command = DifferentialCommand(0.0, 0.0)
            for i in range(self.config.shutdown_zero_repeats):
                if i:
                    await asyncio.sleep(0.02)
                self._send_command(self._command)
            self._transport.close()
            self._transport = None
        for fut in self._pending.values():
            fut.cancel()
        self._pending.clear()

    async def __aenter__(self) -> RobuboxDriver:
        await self.start()
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.stop()

    # --- start-up ------------------------------------------------------------------------
    async def _handshake(self) -> BaseInfo:
        cfg = self.config
        directory = await self._get(ServiceId.DIRECTORY, DirectoryReply)
        services = tuple(e.service for e in directory.entries)
        for needed in (
            ServiceId.NOTIFICATION,
            ServiceId.BATTERY,
            ServiceId.LOCALIZATION,
            ServiceId.DIFFERENTIAL,
        ):
            if needed not in services:
                raise RobuboxError(
                    f"robuBOX directory lacks service {needed.value} "
                    f"({needed.name}); it lists {services}"
                )
        diff = await self._get(ServiceId.DIFFERENTIAL, DifferentialPropertiesReply)
        try:
            self._limits = CommandLimits.from_properties(diff)
        except ValueError as e:
            raise RobuboxError(f"robuBOX reports unusable Differential limits: {e}") from e
        lim, period = self._limits, cfg.localization_period_s
        self._jump_m = _JUMP_MARGIN * period * max(lim.max_linear_mps, -lim.min_linear_mps)
        self._jump_rad = _JUMP_MARGIN * period * max(lim.max_angular_radps, -lim.min_angular_radps)
        loc = await self._get(ServiceId.LOCALIZATION, LocalizationPropertiesReply)
        bat = await self._get(ServiceId.BATTERY, BatteryPropertiesReply)
        wanted_io: dict[ServiceId, int] = {}
        if cfg.iocard_period_s is not None and ServiceId.IOCARD in services:
            io = await self._get(ServiceId.IOCARD, IoCardPropertiesReply)
            self._layout = StatusLayout(n_ai=io.n_ai, n_ao=io.n_ao, n_di=io.n_di, n_do=io.n_do)
            wanted_io[ServiceId.IOCARD] = _period_cycles("iocard_period_s", cfg.iocard_period_s)
        wanted = {
            **wanted_io,
            ServiceId.DIFFERENTIAL: _period_cycles(
                "differential_period_s", cfg.differential_period_s
            ),
            ServiceId.LOCALIZATION: _period_cycles(
                "localization_period_s", cfg.localization_period_s
            ),
            ServiceId.BATTERY: _period_cycles("battery_period_s", cfg.battery_period_s),
        }
        listed = await self._subscribe_all(wanted)
        k = cfg.wheel_factor
        lim = self._limits
        return BaseInfo(
            services=services,
            limits=lim,
            max_linear_true_mps=min(lim.max_linear_mps, -lim.min_linear_mps) * k,
            max_angular_true_radps=min(lim.max_angular_radps, -lim.min_angular_radps) * k,
            differential=diff,
            localization=loc,
            battery=bat,
            subscriptions=listed,
        )

    async def _subscribe_all(self, wanted: dict[ServiceId, int]) -> dict[int, int]:
        listed: dict[int, int] = {}
        missing = dict(wanted)
        for _ in range(self.config.request_attempts):
            for service, period in missing.items():
                await self._subscribe(service, period)
                self._subscribed.add(service)
            reply = await self._get(ServiceId.NOTIFICATION, NotificationReply)
            listed = {s.service: s.period_cycles for s in reply.subscriptions}
            missing = {s: p for s, p in wanted.items() if listed.get(s) != p}
            if not missing:
                return listed
        names = ", ".join(f"{s.name} every {p * 10} ms" for s, p in missing.items())
        raise RobuboxError(f"robuBOX did not take the subscriptions {names}; it lists {listed}")

    async def _subscribe(self, service: int, period_cycles: int) -> None:
        msg = Subscribe(service, period_cycles, self.config.header)
        # The manual documents no acknowledgement: wait for one briefly, and verify on the
        # Notification service afterwards rather than insisting on it.
        try:
            reply = await self._request(
                msg.encode(), (Action.INSERT, ServiceId.NOTIFICATION), attempts=1
            )
        except RobuboxError:
            return
        if isinstance(reply, Ack) and not reply.ok:
            raise RobuboxError(
                f"robuBOX refused the subscription to service {service}: error {reply.error}"
            )

    async def _get(self, service: ServiceId, expected: type[Any]) -> Any:
        msg = GetProperties(service, self.config.header)
        reply = await self._request(msg.encode(), (Action.GET, service))
        if isinstance(reply, Ack):
            raise RobuboxError(f"robuBOX refused GET {service.name}: error {reply.error}")
        if not isinstance(reply, expected):
            raise RobuboxError(f"robuBOX answered GET {service.name} with {reply!r}")
        return reply

    async def _request(
        self, data: bytes, key: tuple[int, int], attempts: int | None = None
    ) -> ServerTelegram:
        if self._transport is None or self._base is None:
            raise RuntimeError("RobuboxDriver is not started")
        n = self.config.request_attempts if attempts is None else attempts
        async with self._lock:
            for attempt in range(n):
                fut: asyncio.Future[ServerTelegram] = asyncio.get_running_loop().create_future()
                self._pending[key] = fut
                if attempt:
                    self.stats.request_retries += 1
                self._sendto(data)
                try:
                    return await asyncio.wait_for(fut, self.config.request_timeout_s)
                except TimeoutError:
                    continue
                finally:
                    self._pending.pop(key, None)
        host, port = self._base
        raise RobuboxError(
            f"robuBOX at {host}:{port} did not answer {data.hex(' ')} after {n} attempt(s)"
        )

    # --- running -------------------------------------------------------------------------
    def _send_command(self, cmd: DifferentialCommand) -> None:
        if self._transport is None or self._base is None:
            return
        self._sendto(cmd.encode())
        self.stats.commands_sent += 1
        self._last_sent_s = self.now()

    async def _housekeeping(self) -> None:
        cfg = self.config
        while True:
            await asyncio.sleep(cfg.tick_s)
            now = self.now()
            if now - self._last_sent_s >= cfg.command_period_s:
                self._send_command(self._command)
            silent = now - self._last_feedback_s
            if not self._feedback_lost and silent > cfg.feedback_timeout_s:
                self._feedback_lost = True
                self.stats.feedback_losses += 1
                log.warning("robubox: no Differential status for %.2f s", silent)
                self._publish(FeedbackLost(now, silent))
            if self._feedback_lost:
                self._maybe_rehandshake()

    def _maybe_rehandshake(self) -> None:
        wall = asyncio.get_running_loop().time()
        busy = self._rehandshake is not None and not self._rehandshake.done()
        if busy or wall - self._last_rehandshake_wall < self.config.rehandshake_period_s:
            return
        self._last_rehandshake_wall = wall
        self._rehandshake = asyncio.create_task(self._handshake_again(), name="robubox-rehandshake")

    async def _handshake_again(self) -> None:
        """The base may have rebooted: read it again and re-subscribe (the command in force
        keeps being re-sent meanwhile, so a base that comes back drives as commanded)."""
        self.stats.rehandshakes += 1
        try:
            info = await self._handshake()
        except RobuboxError as e:
            log.debug("robubox: handshake again failed: %s", e)
            return
        self.info = info
        self.stats.rehandshakes_ok += 1
        # Its odometry may have restarted at zero: anchor afresh at the next status.
        self._odo_prev = None
        log.warning("robubox: base answered again; directory, properties and subscriptions re-read")

    def _sendto(self, data: bytes) -> None:
        assert self._transport is not None and self._base is not None
        if self.raw_tap is not None:
            self.raw_tap(self.now(), "tx", data)
        self._transport.sendto(data, self._base)

    def _received(self, data: bytes, addr: Addr) -> None:
        if self.raw_tap is not None:
            self.raw_tap(self.now(), "rx", data)
        self.stats.datagrams += 1
        if addr != self._base:
            self.stats.foreign += 1
            return
        try:
            msg = decode_server(data, self._layout)
        except PureDecodeError as e:
            self.stats.malformed += 1
            log.debug("robubox: malformed datagram: %s", e)
            return
        if isinstance(msg, DifferentialStatus | LocalizationStatus | BatteryStatus | IoCardStatus):
            if msg.SERVICE in self._subscribed:
                self.stats.statuses += 1
                self._on_status(msg)
                return
        else:
            key = _reply_key(msg)
            fut = self._pending.get(key) if key is not None else None
            if fut is not None and not fut.done():
                fut.set_result(msg)
                return
        self.stats.unexpected += 1

    def _on_status(
        self, msg: DifferentialStatus | LocalizationStatus | BatteryStatus | IoCardStatus
    ) -> None:
        now = self.now()
        k = self.config.wheel_factor
        base_t = ticks_to_s(msg.timestamp_ticks)
        if isinstance(msg, IoCardStatus):
            di = msg.digital_inputs

            def bit(i: int) -> bool:
                return i < len(di) and di[i]

            self.iocard = IoCardSample(now, base_t, bit(0), bit(1), bit(_DI_BUTTON_A), msg)
            self._publish(self.iocard)
        elif isinstance(msg, DifferentialStatus):
            silent = now - self._last_feedback_s
            self._last_feedback_s = now
            if self._feedback_lost:
                self._feedback_lost = False
                self._publish(FeedbackRestored(now, silent))
            self.differential = DifferentialSample(
                now,
                base_t,
                msg.target_linear_mps * k,
                msg.target_angular_radps * k,
                msg.current_linear_mps * k,
                msg.current_angular_radps * k,
                msg,
            )
            self._publish(self.differential)
        elif isinstance(msg, LocalizationStatus):
            base = OdometryPose(msg.x_m, msg.y_m, msg.heading_rad)
            prev = self._odo_prev
            # A jump no wheel could make between two statuses is a pose replaced (by us or by
            # another client) or reset: re-anchor rather than rescale it as motion.
            jumped = prev is not None and (
                math.hypot(base.x_m - prev.x_m, base.y_m - prev.y_m) > self._jump_m
                or abs(math.remainder(base.heading_rad - prev.heading_rad, 2 * math.pi))
                > self._jump_rad
            )
            if prev is None or self._odo_true is None or jumped:
                self._odo_true = OdometryPose(msg.x_m * k, msg.y_m * k, msg.heading_rad)
            else:
                self._odo_true = rescale_odometry(self._odo_true, prev, base, k)
            self._odo_prev = base
            p = self._odo_true
            self.localization = LocalizationSample(
                now, base_t, p.x_m, p.y_m, p.heading_rad, msg.valid, msg.flags, msg
            )
            self._publish(self.localization)
        else:
            self.battery = BatterySample(
                now, base_t, BatteryState(msg.state), msg.remaining_pct, msg
            )
            self._publish(self.battery)

    def _publish(self, event: BaseEvent) -> None:
        for listener in self._listeners:
            try:
                listener(event)
            except Exception:
                self.stats.listener_errors += 1
                log.exception("robubox: listener failed on %r", event)
