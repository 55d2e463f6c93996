"""Ashtech MB100 driver: configure query-first, then stream `$PASHR,POS` with receive times.

Configuration (device note §3–4), writing only what differs, since settings go to flash:
1. `$PASHQ,PRT,<port>` → `$PASHR,PRT,<port>,<code>`; if the code is not the wanted baud,
   `$PASHS,SPD` then switch the host and ask again (ports A and B; USB port C has no baud).
2. Listen `probe_s`: if POS already arrives at the wanted rate, write nothing more.
3. Otherwise, for 20 Hz then 10 Hz then 5 Hz (from the wanted rate down): `$PASHS,POP,<rate>`
   first — it resets the receiver and all output rates — then, after `reset_wait_s`,
   `$PASHS,NME,POS,<port>,ON,<interval>`; a NAK to either moves on to the next lower rate.
"""

from __future__ import annotations

import itertools
import statistics
from collections.abc import Callable
from dataclasses import dataclass

from altar.drivers.serial_port import Clock, NmeaSerialDevice
from altar.nmea import DecoderEvent, PashrPos, PashrReply, frame

#: Ashtech baud codes (SPD, INI, PRT) [M p.99].
MB100_BAUD_CODES = {
    1200: 2,
    2400: 3,
    4800: 4,
    9600: 5,
    19200: 6,
    38400: 7,
    57600: 8,
    115200: 9,
    230400: 10,
    460800: 11,
    921600: 12,
}
RATES_HZ = (20, 10, 5)


@dataclass(frozen=True, slots=True)
class Mb100Config:
    path: str
    baudrate: int = 115200  # host speed, and the board port's wanted speed
    port: str = "A"  # the board's port letter the host is wired to (A, B, or C for USB)
    rate_hz: int = 20  # wanted POS rate; falls back to 10 then 5 on NAK
    gga: bool = False  # also enable $GPGGA at the same rate
    listen_only: bool = False  # send nothing (TX-only wiring, or a board set up by hand)
    probe_s: float = 1.0
    reply_timeout_s: float = 1.0
    reset_wait_s: float = 1.0  # after POP, the receiver restarts
    stale_after_s: float = 0.5
    reopen_interval_s: float = 0.5

    def __post_init__(self) -> None:
        if self.port not in ("A", "B", "C"):
            raise ValueError(f"MB100 port must be A, B or C, got {self.port!r}")
        if self.rate_hz not in RATES_HZ:
            raise ValueError(f"POS rate must be one of {RATES_HZ} Hz, got {self.rate_hz}")
        if self.port != "C" and self.baudrate not in MB100_BAUD_CODES:
            raise ValueError(f"baud {self.baudrate} has no MB100 code")


def _reply(*names: str) -> Callable[[DecoderEvent], bool]:
    def match(ev: DecoderEvent) -> bool:
        return isinstance(ev, PashrReply) and ev.name in names

    return match


class Mb100Driver(NmeaSerialDevice):
    """`add_listener(cb)`; `start()`; each POS (and GGA) arrives as `Received(t_rx_s, s)`."""

    name = "MB100"

    def __init__(self, config: Mb100Config, clock: Clock) -> None:
        super().__init__(
            config.path,
            config.baudrate,
            clock,
            stale_after_s=config.stale_after_s,
            reopen_interval_s=config.reopen_interval_s,
        )
        self.config = config
        self.rate_hz: int | None = None  # the POS rate configuration settled on
        self.commands_sent: list[bytes] = []

    def send(self, data: bytes) -> None:
        self.commands_sent.append(data)
        super().send(data)

    async def _ask(self, command: str, *replies: str) -> PashrReply | None:
        self.send(frame(command))
        ev = await self.wait_for(_reply(*replies), self.config.reply_timeout_s)
        return ev if isinstance(ev, PashrReply) else None

    async def configure(self) -> str:
        c = self.config
        if c.listen_only:
            return "listen only"
        notes: list[str] = []
        if c.port != "C":
            notes.append(await self._baud())
        measured = await self._probe_rate()
        if measured is not None and abs(measured - c.rate_hz) <= 0.2 * c.rate_hz and not c.gga:
            self.rate_hz = c.rate_hz
            return "; ".join([*notes, f"POS already at {measured:.1f} Hz: nothing written"])
        for rate in (r for r in RATES_HZ if r <= c.rate_hz):
            pop = await self._ask(f"PASHS,POP,{rate}", "ACK", "NAK")
            if pop is None or pop.name == "NAK":
                notes.append(f"POP {rate} {'NAK' if pop else 'unanswered'}")
                continue
            await self.collect(c.reset_wait_s)  # the receiver restarts; outputs are off now
            interval = f"{1.0 / rate:g}"
            nme = await self._ask(f"PASHS,NME,POS,{c.port},ON,{interval}", "ACK", "NAK")
            if nme is None or nme.name == "NAK":
                notes.append(f"POS at {rate} Hz {'NAK' if nme else 'unanswered'}")
                continue
            if c.gga:
                gga = await self._ask(f"PASHS,NME,GGA,{c.port},ON,{interval}", "ACK", "NAK")
                notes.append("GGA on" if gga is not None and gga.name == "ACK" else "GGA refused")
            self.rate_hz = rate
            notes.append(f"POS at {rate} Hz")
            return "; ".join(notes)
        notes.append("no POS rate accepted")
        return "; ".join(notes)

    async def _baud(self) -> str:
        c = self.config
        want = MB100_BAUD_CODES[c.baudrate]
        prt = await self._ask(f"PASHQ,PRT,{c.port}", "PRT")
        if prt is None or len(prt.fields) < 2 or not prt.fields[1].isdigit():
            return "no PRT reply"
        code = int(prt.fields[1])
        if code == want:
            return f"port {c.port} at code {code}"
        # The ACK may come at either speed [M]: send, switch the host, then confirm.
        self.send(frame(f"PASHS,SPD,{c.port},{want}"))
        await self.collect(0.2)
        self.port.set_baudrate(c.baudrate)
        again = await self._ask(f"PASHQ,PRT,{c.port}", "PRT")
        ok = again is not None and again.fields[1:2] == (str(want),)
        return f"port {c.port} code {code} → {want}{'' if ok else ' (not confirmed)'}"

    async def _probe_rate(self) -> float | None:
        # The sentences' own UTC times, not receive times: link and loop jitter bunch them.
        times = [
            ev.utc_s
            for _, ev in await self.collect(self.config.probe_s)
            if isinstance(ev, PashrPos) and ev.utc_s is not None
        ]
        if len(times) < 3:
            return None
        dt = statistics.median((b - a) % 86400.0 for a, b in itertools.pairwise(times))
        return 1.0 / dt if dt > 0 else None
