"""OceanServer OS5000 driver: configure query-first over the ESC dialogue, stream `$OHPR`.

Each setting is asked before it is written (device note §4): `ESC <letter>` makes the compass
print the current value; if it is already right the driver answers ESC (nothing is written to
flash), else it types the value and SPACE and waits for `Flash Write`. Settings: output format
(`*`, 2 = $OHPR), field mask (`X`), rate (`R`). A baud change (`B`) only takes effect after a
power cycle: the driver stores it once and reports that, it never loops on it. With TX-only
wiring (`listen_only`) nothing is sent.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

from altar.drivers.serial_port import Clock, NmeaSerialDevice
from altar.nmea import DecoderEvent, OhprLayout, TextLine

ESC = b"\x1b"
OS5000_BAUD_CODES = {4800: 0, 9600: 1, 14400: 2, 19200: 3, 38400: 4, 57600: 5, 115200: 6}
_VALUE = re.compile(rb"=\s*(-?\d+)\s*$")


@dataclass(frozen=True, slots=True)
class Os5000Config:
    path: str
    baudrate: int = 19200  # the host's speed (the compass's current baud)
    layout: OhprLayout = field(default_factory=OhprLayout)  # heading, Mx, My, Mz
    rate_hz: int = 20
    target_baudrate: int | None = None  # store a new compass baud (needs a power cycle)
    listen_only: bool = False
    reply_timeout_s: float = 1.0
    stale_after_s: float = 0.5
    reopen_interval_s: float = 0.5

    def __post_init__(self) -> None:
        if not (1 <= self.rate_hz <= 40):
            raise ValueError(f"OS5000 rate must be 1..40 Hz, got {self.rate_hz}")
        for b in (self.baudrate, self.target_baudrate):
            if b is not None and b not in OS5000_BAUD_CODES:
                raise ValueError(f"OS5000 baud {b} is not one of {sorted(OS5000_BAUD_CODES)}")


class Os5000Driver(NmeaSerialDevice):
    """`add_listener(cb)`; `start()`; each `$OHPR` arrives as `Received(t_rx_s, Ohpr)`."""

    name = "OS5000"

    def __init__(self, config: Os5000Config, clock: Clock) -> None:
        super().__init__(
            config.path,
            config.baudrate,
            clock,
            ohpr_layout=config.layout,
            stale_after_s=config.stale_after_s,
            reopen_interval_s=config.reopen_interval_s,
        )
        self.config = config
        self.written: list[str] = []  # settings written to flash (query-first keeps it short)
        self.needs_power_cycle = False

    async def query(self, letter: str) -> int | None:
        """Open the dialogue for `letter` and read the current value (dialogue left open)."""
        self.send(ESC + letter.encode())
        ev = await self.wait_for(
            lambda e: isinstance(e, TextLine) and _VALUE.search(e.data) is not None,
            self.config.reply_timeout_s,
        )
        if not isinstance(ev, TextLine):
            return None
        m = _VALUE.search(ev.data)
        return int(m.group(1)) if m else None

    async def ensure(self, letter: str, wanted: int) -> str:
        current = await self.query(letter)
        if current is None:
            self.send(ESC)
            return f"{letter}: no answer"
        if current == wanted:
            self.send(ESC)  # leave the dialogue without writing flash
            return f"{letter}={current}"
        self.send(f"{wanted} ".encode())
        ev = await self.wait_for(self._end_of_dialogue, self.config.reply_timeout_s)
        if isinstance(ev, TextLine) and b"Flash Write" in ev.data:
            self.written.append(f"{letter}={wanted}")
            return f"{letter}: {current} → {wanted}"
        self.send(ESC)
        return f"{letter}: {current}, {wanted} refused"

    @staticmethod
    def _end_of_dialogue(ev: DecoderEvent) -> bool:
        return isinstance(ev, TextLine) and (b"Flash Write" in ev.data or b"range" in ev.data)

    async def configure(self) -> str:
        c = self.config
        if c.listen_only:
            return "listen only"
        notes = [
            await self.ensure("*", 2),
            await self.ensure("X", c.layout.mask),
            await self.ensure("R", c.rate_hz),
        ]
        if c.target_baudrate is not None:
            want = OS5000_BAUD_CODES[c.target_baudrate]
            note = await self.ensure("B", want)
            if OS5000_BAUD_CODES[c.baudrate] != want and "refused" not in note:
                self.needs_power_cycle = True
                note += f" (takes effect after a power cycle; host stays at {c.baudrate})"
            notes.append(note)
        return "; ".join(notes)
