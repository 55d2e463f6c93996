"""A robuBOX on loopback UDP: the `RobuboxBase` state machine behind an asyncio socket.

Replies go to each request's source address, statuses to the address each subscription came
from (device note §1, §14). The base is ticked every `tick_s` of wall time; its own time, which
the watchdog, the status periods and the timestamps use, comes from `clock` (seconds since
power-on): wall time by default, a scaled or shared-world clock when the caller gives one.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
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

    def now(self) -> float:
        """The base's time: seconds since power-on."""
        if self._clock is not None:
            return self._clock()
        return asyncio.get_running_loop().time() - self._t0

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

    def send_raw(self, data: bytes, addr: Addr) -> None:
        """Send arbitrary bytes from the base's socket (fuzzing a client)."""
        if self._transport is not None:
            self._transport.sendto(data, addr)

    # --- internals ---------------------------------------------------------------------
    def _received(self, data: bytes, addr: Addr) -> None:
        if self.tap is not None:
            self.tap(data, addr)
        if self._paused:
            return
        self._send(self.base.handle(data, addr, self.now()))

    def _send(self, out: list[tuple[bytes, Addr]]) -> None:
        if self._paused or self._transport is None:
            return
        for data, addr in out:
            self._transport.sendto(data, addr)

    async def _run(self) -> None:
        while True:
            self._send(self.base.tick(self.now()))
            await asyncio.sleep(self.config.tick_s)
