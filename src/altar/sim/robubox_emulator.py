"""A robuBOX on loopback UDP: the `RobuboxBase` state machine behind an asyncio socket.

Replies go to each request's source address, statuses to the address each subscription came
from (device note §1, §14). The base is ticked every `tick_s` of wall time; its own time, which
the watchdog, the status periods and the timestamps use, comes from `clock` (seconds since
power-on): wall time by default, a scaled or shared-world clock when the caller gives one.
"""

from __future__ import annotations

import asyncio
import contextlib
import functools
import logging
import random
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from altar.sim.robubox_base import (
    Addr,
    BaseConfig,
    RobuboxBase,
    StandaloneVehicle,
    VehicleModel,
)
from altar.vehicle import ROBUROC4, VehicleParams

log = logging.getLogger(__name__)

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 60000


@dataclass(frozen=True, slots=True)
class EmulatorConfig:
    """Where the emulator listens and how often it ticks; `base` configures the robuBOX."""

    host: str = DEFAULT_HOST
    port: int = DEFAULT_PORT  # 0 = any free port (tests)
    #: Wall-clock period of the base's tick (s): status timing resolution.
    tick_s: float = 0.005
    base: BaseConfig = field(default_factory=BaseConfig)

    def __post_init__(self) -> None:
        if not 0 <= self.port <= 65535:
            raise ValueError(f"EmulatorConfig.port must be 0..65535, got {self.port!r}")
        if not 0.0 < self.tick_s <= 0.1:
            raise ValueError(f"EmulatorConfig.tick_s must be in (0, 0.1] s, got {self.tick_s!r}")


@dataclass(slots=True)
class LinkImpairment:
    """What a faulty network does to the datagrams of one direction (altar.sim.faults):
    each is lost with loss_pct %, sent twice with duplicate_pct %, held back behind the next
    one with reorder_pct %, and goes delay_s (wall s) late. All zero: a clean link."""

    loss_pct: float = 0.0
    duplicate_pct: float = 0.0
    reorder_pct: float = 0.0
    delay_s: float = 0.0

    @property
    def clean(self) -> bool:
        return not (self.loss_pct or self.duplicate_pct or self.reorder_pct or self.delay_s)


@dataclass(slots=True)
class ImpairmentCounters:
    lost: int = 0
    duplicated: int = 0
    reordered: int = 0
    delayed: int = 0


class _Impaired:
    """One direction through a LinkImpairment, with its own seeded random stream."""

    #: A datagram held back for reordering goes anyway after this long (wall s) alone.
    HOLD_S = 0.05

    def __init__(self, seed: int) -> None:
        self.impairment = LinkImpairment()
        self.counters = ImpairmentCounters()
        self._rng = random.Random(seed)
        self._held: tuple[Callable[[], None], asyncio.TimerHandle] | None = None

    def pass_on(self, deliver: Callable[[], None]) -> None:
        imp, rng, n = self.impairment, self._rng, self.counters
        if imp.clean:
            self._release()
            deliver()
            return
        if rng.random() * 100.0 < imp.loss_pct:
            n.lost += 1
            return
        copies = 2 if rng.random() * 100.0 < imp.duplicate_pct else 1
        n.duplicated += copies - 1
        loop = asyncio.get_running_loop()

        def send() -> None:
            for _ in range(copies):
                deliver()

        out = send
        if imp.delay_s > 0.0:
            n.delayed += 1
            delay = imp.delay_s

            def out() -> None:
                loop.call_later(delay, send)

        if self._held is None and rng.random() * 100.0 < imp.reorder_pct:
            n.reordered += 1
            self._held = (out, loop.call_later(self.HOLD_S, self._release))
            return
        out()
        self._release()  # the held one goes after the one that overtook it

    def _release(self) -> None:
        if self._held is not None:
            out, timer = self._held
            self._held = None
            timer.cancel()
            out()

    def close(self) -> None:
        if self._held is not None:
            self._held[1].cancel()
            self._held = None


class _Protocol(asyncio.DatagramProtocol):
    def __init__(self, owner: RobuboxEmulator) -> None:
        self._owner = owner

    def datagram_received(self, data: bytes, addr: tuple[Any, ...]) -> None:
        self._owner._received(data, (str(addr[0]), int(addr[1])))

    def error_received(self, exc: Exception) -> None:
        # ICMP port-unreachable from a vanished subscriber: not fatal for a server.
        log.debug("robubox emulator: socket error %s", exc)


class RobuboxEmulator:
    """Serve one emulated robuBOX until `stop()`.

    `model` defaults to a fresh `StandaloneVehicle`. To plug in the shared World, pass
    `model=world, advance_model=False, clock=lambda: world.t` and let the runtime advance it.
    """

    def __init__(
        self,
        config: EmulatorConfig | None = None,
        model: VehicleModel | None = None,
        *,
        clock: Callable[[], float] | None = None,
        params: VehicleParams = ROBUROC4,
        advance_model: bool = True,
    ) -> None:
        self.config = config if config is not None else EmulatorConfig()
        if model is None:
            model = StandaloneVehicle(params, wheel_factor=self.config.base.wheel_factor)
        self.model = model
        self.base = RobuboxBase(model, self.config.base, params, advance_model=advance_model)
        self._clock = clock
        self._t0 = 0.0
        self._transport: asyncio.DatagramTransport | None = None
        self._task: asyncio.Task[None] | None = None
        self._paused = False
        self._powered = True
        self._params = params
        self._advance_model = advance_model
        #: Power-on time on `clock`: the base's own time (ticks, watchdog) restarts at a boot.
        self._boot_s = 0.0
        self.boots = 0
        #: The network between the robot and the base (altar.sim.fault_injector sets them).
        self.to_base = _Impaired(seed=1)
        self.from_base = _Impaired(seed=2)
        #: Called with every datagram received (before pausing drops it): for tests and capture.
        self.tap: Callable[[bytes, Addr], None] | None = None

    # --- lifecycle ---------------------------------------------------------------------
    async def start(self) -> None:
        loop = asyncio.get_running_loop()
        self._t0 = loop.time()
        transport, _ = await loop.create_datagram_endpoint(
            lambda: _Protocol(self), local_addr=(self.config.host, self.config.port)
        )
        self._transport = transport
        self._task = asyncio.create_task(self._run(), name="robubox-emulator")
        log.debug("robubox emulator listening on %s:%d", *self.address)

    async def stop(self) -> None:
        if self._task is not None:
            self._task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._task
            self._task = None
        self.to_base.close()
        self.from_base.close()
        if self._transport is not None:
            self._transport.close()
            self._transport = None

    async def __aenter__(self) -> RobuboxEmulator:
        await self.start()
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.stop()

    @property
    def address(self) -> Addr:
        """The bound (host, port): with port 0 in the config, the one the OS chose."""
        if self._transport is None:
            raise RuntimeError("RobuboxEmulator is not started")
        host, port = self._transport.get_extra_info("sockname")[:2]
        return str(host), int(port)

    def _clock_now(self) -> float:
        if self._clock is not None:
            return self._clock()
        return asyncio.get_running_loop().time() - self._t0

    def now(self) -> float:
        """The base's time: seconds since power-on."""
        return self._clock_now() - self._boot_s

    # --- test and operator switches ------------------------------------------------------
    def pause(self) -> None:
        """Freeze the link: drop every datagram in and send nothing out. The base keeps running,
        so its watchdog stops the wheels as a real one would."""
        self._paused = True

    def resume(self) -> None:
        self._paused = False

    @property
    def paused(self) -> bool:
        return self._paused

    @property
    def powered(self) -> bool:
        return self._powered

    def power_off(self) -> None:
        """The base loses power: the motors stop, nothing is answered or sent."""
        self._powered = False
        self.model.set_command(0.0, 0.0)

    def power_on(self) -> None:
        """The base boots afresh on the same address: no subscriptions, odometry at zero,
        its clock at zero, counters kept (they are the emulator's, not the base's)."""
        counters = self.base.counters
        self.base = RobuboxBase(
            self.model, self.config.base, self._params, advance_model=self._advance_model
        )
        self.base.counters = counters
        self._boot_s = self._clock_now()
        self.boots += 1
        self._powered = True

    def send_raw(self, data: bytes, addr: Addr) -> None:
        """Send arbitrary bytes from the base's socket (fuzzing a client)."""
        if self._transport is not None:
            self._transport.sendto(data, addr)

    # --- internals ---------------------------------------------------------------------
    def _received(self, data: bytes, addr: Addr) -> None:
        if self.tap is not None:
            self.tap(data, addr)
        self.to_base.pass_on(lambda: self._handle(data, addr))

    def _handle(self, data: bytes, addr: Addr) -> None:
        if self._paused or not self._powered:
            return
        self._send(self.base.handle(data, addr, self.now()))

    def _send(self, out: list[tuple[bytes, Addr]]) -> None:
        if self._paused or not self._powered or self._transport is None:
            return
        for data, addr in out:
            self.from_base.pass_on(functools.partial(self._sendto, data, addr))

    def _sendto(self, data: bytes, addr: Addr) -> None:
        if self._transport is not None and not self._paused:
            self._transport.sendto(data, addr)

    async def _run(self) -> None:
        while True:
            if self._powered:
                self._send(self.base.tick(self.now()))
            await asyncio.sleep(self.config.tick_s)
