"""The scenario's `[faults]` applied to the byte-level emulators, on the world's clock.

`update(t)` is called as the world advances (each 10 ms step): a fault whose interval has begun
is switched on in its emulator, one whose interval has ended is switched off. GPS and compass:
unplug (the pty and its symlink vanish; the driver reopens when it is back), silence (nothing is
written, commands are not answered), garbage (line noise instead of sentences), RTK float. The
robuBOX: loss, delay, duplication, reordering per direction (`LinkImpairment`), and a reboot
(powered off for the fault's duration, then a fresh base on the same address).
"""

from __future__ import annotations

import logging
import random
from collections.abc import Callable
from dataclasses import dataclass

from altar.sim.compass_emulator import CompassEmulator
from altar.sim.faults import Fault, Faults
from altar.sim.gps_emulator import GpsEmulator
from altar.sim.pty_link import PtyEmulator
from altar.sim.robubox_emulator import LinkImpairment, RobuboxEmulator

log = logging.getLogger(__name__)


def line_noise(rng: random.Random) -> Callable[[bytes], bytes]:
    """Bytes of a broken line: as many as the device wrote, printable noise and line ends but
    never a `$`, so no sentence can start (and none can pass a checksum by chance)."""
    alphabet = bytes(b for b in range(0x20, 0x7F) if b not in b"$*") + b"\r\n"

    def corrupt(data: bytes) -> bytes:
        return bytes(rng.choice(alphabet) for _ in data)

    return corrupt


@dataclass(frozen=True, slots=True)
class FaultEvent:
    """A fault switched on (`started`) or off at world time `t_s`."""

    t_s: float
    fault: Fault
    started: bool


class FaultInjector:
    """Switches `faults` on and off in the emulators as `update(t)` passes their times.

    `time_scale`: robot seconds per wall second (a base delay is a robot-time figure; the
    emulator's timers run on the wall)."""

    def __init__(
        self,
        faults: Faults,
        gps: GpsEmulator,
        compass: CompassEmulator,
        base: RobuboxEmulator,
        *,
        seed: int = 1,
        time_scale: float = 1.0,
    ) -> None:
        self.faults = faults
        self.gps = gps
        self.compass = compass
        self.base = base
        self.time_scale = time_scale
        self._rng = random.Random(seed * 7919 + 11)
        self._on: set[Fault] = set()
        self.events: list[FaultEvent] = []
        #: Called with each event as it happens (the simulated robot logs and measures them).
        self.listener: Callable[[FaultEvent], None] | None = None

    def update(self, t_s: float) -> None:
        if not self.faults:
            return
        for f in self.faults.all:
            on = f.active(t_s)
            if on == (f in self._on):
                continue
            if on:
                self._on.add(f)
            else:
                self._on.discard(f)
            self._apply(f, on)
            ev = FaultEvent(t_s, f, on)
            self.events.append(ev)
            log.info("fault %s: %s", "on" if on else "off", f.describe())
            if self.listener is not None:
                self.listener(ev)
        self._impair()

    def _apply(self, f: Fault, on: bool) -> None:
        if f.device == "base":
            if f.kind == "reboot":
                if on:
                    self.base.power_off()
                else:
                    self.base.power_on()
            return  # the link faults are combined in _impair
        emu: PtyEmulator = self.gps if f.device == "gps" else self.compass
        if f.kind == "unplug":
            if on:
                emu.unplug()
            else:
                emu.replug()
        elif f.kind == "silence":
            emu.muted = on
        elif f.kind == "garbage":
            emu.corrupt = line_noise(self._rng) if on else None
        elif f.kind == "float":
            self.gps.force_float = on

    def _impair(self) -> None:
        """The base link's impairment per direction: the worst of the faults active on it."""
        for direction, way in (("to_base", self.base.to_base), ("from_base", self.base.from_base)):
            imp = LinkImpairment()
            for f in self._on:
                if f.device != "base" or f.direction not in ("both", direction):
                    continue
                if f.kind == "loss":
                    imp.loss_pct = max(imp.loss_pct, f.pct)
                elif f.kind == "duplicate":
                    imp.duplicate_pct = max(imp.duplicate_pct, f.pct)
                elif f.kind == "reorder":
                    imp.reorder_pct = max(imp.reorder_pct, f.pct)
                elif f.kind == "delay":
                    imp.delay_s = max(imp.delay_s, f.delay_s / self.time_scale)
            way.impairment = imp

    async def close(self) -> None:
        """Everything back to clean (a device left unplugged is plugged back in)."""
        for f in list(self._on):
            if f.kind == "unplug" or f.kind == "reboot":
                continue  # the emulators are being stopped anyway
            self._apply(f, False)
        self._on.clear()
        self._impair()
