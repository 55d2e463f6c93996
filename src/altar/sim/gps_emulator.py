"""Ashtech MB100 emulator: the world's GPS fixes as the exact bytes the board writes.

`Mb100Device` is the board's behaviour, sans-IO: commands in → replies out (`$PASHR,ACK`/`NAK`,
`$PASHR,PRT`), fixes in → `$PASHR,POS` (and `$GPGGA` when enabled) at the configured interval,
formatted like the real capture (7-decimal minutes, zero-padded speed and altitude).
`GpsEmulator` puts it on a pty (see pty_link) and feeds it from anything with `pop_gps()` —
the shared `altar.sim.world.World` in `altar robot`, a small fake in tests.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

from altar.nmea import Framer, NmeaError, frame, split_checked
from altar.nmea.fields import KNOT_MPS
from altar.nmea.framer import Frame
from altar.rtk.rtcm import RtcmFramer
from altar.sim.pty_link import PtyEmulator

#: Output intervals NME accepts for position messages (s), [M p.72–73] (whole minutes beyond).
NME_INTERVALS_S = (0.05, 0.1, 0.2, 0.5, 1, 2, 3, 4, 5, 6, 10, 12, 15, 20, 30, 60, 120)
POP_RATES_HZ = (5, 10, 20)
BAUD_CODES = {
    2: 1200,
    3: 2400,
    4: 4800,
    5: 9600,
    6: 19200,
    7: 38400,
    8: 57600,
    9: 115200,
    10: 230400,
    11: 460800,
    12: 921600,
    13: 1428571,
    14: 2500000,
    15: 5000000,
}
_GGA_QUALITY = {0: 1, 1: 2, 2: 5, 3: 4, 5: 6}  # POS mode → GGA quality
ACK = frame("PASHR,ACK")
NAK = frame("PASHR,NAK")


class FixLike(Protocol):
    """What the emulator reads of a fix (altar.sim.world.GpsFix has all of it)."""

    @property
    def t_fix_s(self) -> float: ...
    @property
    def lat_deg(self) -> float: ...
    @property
    def lon_deg(self) -> float: ...
    @property
    def alt_m(self) -> float: ...
    @property
    def speed_mps(self) -> float: ...
    @property
    def course_deg(self) -> float: ...
    @property
    def position_mode(self) -> int: ...
    @property
    def satellites(self) -> int: ...


class GpsSource(Protocol):
    def pop_gps(self) -> Sequence[FixLike]: ...


@dataclass(frozen=True, slots=True)
class Mb100Params:
    """The board's state at power-on (what its flash holds) and its fixed properties."""

    port: str = "A"  # the board port the host is wired to
    baud_code: int = 9  # 115 200 Bd
    pos_interval_s: float | None = 0.05  # POS on at 20 Hz; None = off
    gga_interval_s: float | None = None
    pop_hz: int = 20
    max_rate_hz: int = 20  # firmware option: 20 with [W], 10 with [T], 5 without
    firmware: str = "Hp23"
    #: UTC time of day at world t = 0 (the power-on epoch; GpsEmulator may move it, see there).
    utc_at_t0_s: float = 10 * 3600.0
    correction_age_s: float = 0.4
    dops: tuple[float, float, float, float] = (1.7, 0.9, 1.4, 0.9)  # PDOP HDOP VDOP TDOP
    geoid_separation_m: float = 40.0  # for GGA's MSL altitude

    def __post_init__(self) -> None:
        if self.port not in "ABC" or len(self.port) != 1:
            raise ValueError(f"MB100 port must be A, B or C, got {self.port!r}")
        if self.baud_code not in BAUD_CODES:
            raise ValueError(f"baud code {self.baud_code} is not one of {sorted(BAUD_CODES)}")
        if self.pop_hz not in POP_RATES_HZ or self.max_rate_hz not in POP_RATES_HZ:
            raise ValueError(f"POP and option rates must be in {POP_RATES_HZ}: {self!r}")


def _ddmm(value: float, deg_digits: int, decimals: int = 7) -> str:
    # Integer arithmetic on 1e-7 minutes, so rounding never prints 60 minutes.
    scale = 10**decimals
    total = round(abs(value) * 60 * scale)
    deg, rem = divmod(total, 60 * scale)
    minutes, frac = divmod(rem, scale)
    return f"{deg:0{deg_digits}d}{minutes:02d}.{frac:0{decimals}d}"


def _hhmmss(seconds: float) -> str:
    cs = round(seconds * 100) % (86400 * 100)
    h, rem = divmod(cs, 360000)
    m, rem = divmod(rem, 6000)
    return f"{h:02d}{m:02d}{rem // 100:02d}.{rem % 100:02d}"


def _signed_padded(value: float) -> str:
    # The board writes `000.009` and `-000.003`.
    return f"{value:08.3f}" if value < 0 else f"{value:07.3f}"


def format_pos(
    fix: FixLike,
    p: Mb100Params,
    vertical_speed_mps: float = 0.0,
    utc_at_t0_s: float | None = None,
) -> bytes:
    """One `$PASHR,POS` line, byte for byte in the style of the real capture.

    Its UTC is the fix's true time (GPS time) plus the epoch: `utc_at_t0_s`, else the params'."""
    epoch = p.utc_at_t0_s if utc_at_t0_s is None else utc_at_t0_s
    lat, lon = fix.lat_deg, fix.lon_deg
    age = f"{p.correction_age_s:.1f}" if fix.position_mode in (1, 2, 3) else ""
    course = fix.course_deg % 360.0
    course = 0.0 if round(course, 1) >= 360.0 else course
    body = (
        f"PASHR,POS,{fix.position_mode},{fix.satellites:02d},"
        f"{_hhmmss(epoch + fix.t_fix_s)},"
        f"{_ddmm(lat, 2)},{'N' if lat >= 0 else 'S'},{_ddmm(lon, 3)},{'E' if lon >= 0 else 'W'},"
        f"{_signed_padded(fix.alt_m)},{age},{course:05.1f},"
        f"{fix.speed_mps / KNOT_MPS:07.3f},{_signed_padded(vertical_speed_mps / 0.1)},"
        f"{p.dops[0]:.1f},{p.dops[1]:.1f},{p.dops[2]:.1f},{p.dops[3]:.1f},{p.firmware}"
    )
    return frame(body)


def format_gga(fix: FixLike, p: Mb100Params, utc_at_t0_s: float | None = None) -> bytes:
    """One `$GPGGA` line (6-decimal minutes, as in the manual's example)."""
    epoch = p.utc_at_t0_s if utc_at_t0_s is None else utc_at_t0_s
    lat, lon = fix.lat_deg, fix.lon_deg
    quality = _GGA_QUALITY.get(fix.position_mode, 0)
    body = (
        f"GPGGA,{_hhmmss(epoch + fix.t_fix_s)},"
        f"{_ddmm(lat, 2, 6)},{'N' if lat >= 0 else 'S'},{_ddmm(lon, 3, 6)},"
        f"{'E' if lon >= 0 else 'W'},{quality},{fix.satellites:02d},{p.dops[1]:.1f},"
        f"{fix.alt_m - p.geoid_separation_m:.3f},M,{p.geoid_separation_m:.3f},M,"
        f"{p.correction_age_s:.1f},1000"
    )
    return frame(body)


@dataclass(slots=True)
class _Output:
    interval_s: float | None
    last_t: float | None = None

    def due(self, t: float) -> bool:
        if self.interval_s is None:
            return False
        if self.last_t is None or t - self.last_t >= self.interval_s - 1e-6:
            self.last_t = t
            return True
        return False


@dataclass(slots=True)
class Mb100Device:
    """The board's behaviour, without I/O. Mutable: it is the device's state."""

    params: Mb100Params = field(default_factory=Mb100Params)
    pop_hz: int = 20
    baud_code: int = 9
    outputs: dict[str, _Output] = field(default_factory=dict)
    flash_writes: int = 0  # set commands that changed the flash (query-first keeps this low)
    #: UTC time of day at world t = 0 now (starts at the params'; the emulator may move it).
    utc_at_t0_s: float = math.nan
    resets: int = 0
    _framer: Framer = field(default_factory=Framer)
    _last_fix: FixLike | None = None
    #: [sensors] rtcm_timeout_s: RTK fixed only within this long of the last CRC-valid 1005 or
    #: MSM frame written to the board; None: corrections assumed (version 1).
    rtcm_timeout_s: float | None = None
    rtcm: RtcmFramer = field(default_factory=RtcmFramer)
    last_rtcm_t_s: float | None = None

    def __post_init__(self) -> None:
        p = self.params
        self.pop_hz, self.baud_code = p.pop_hz, p.baud_code
        if math.isnan(self.utc_at_t0_s):
            self.utc_at_t0_s = p.utc_at_t0_s
        self.outputs = {"POS": _Output(p.pos_interval_s), "GGA": _Output(p.gga_interval_s)}

    def receive(self, data: bytes, t_now_s: float | None = None) -> bytes:
        """Bytes from the host → the board's replies. `t_now_s`: the true time they arrive
        (without it, the time of the latest fix: up to a fix period early, so the board fell to
        float up to 50 ms before its timeout after the last correction)."""
        if self.rtcm_timeout_s is not None:
            for f in self.rtcm.feed(data):
                if f.gives_fix:
                    if t_now_s is not None:
                        self.last_rtcm_t_s = t_now_s
                    else:
                        last = self._last_fix
                        self.last_rtcm_t_s = last.t_fix_s if last is not None else 0.0
        out = b""
        for ev in self._framer.feed(data):
            if isinstance(ev, Frame):
                out += self._command(ev.data)
        return out

    def fixes(self, fixes: Sequence[FixLike]) -> bytes:
        """New fixes → the sentences the enabled outputs write for them."""
        out = b""
        for fix in fixes:
            fix = self._corrected(fix)
            self._last_fix = fix
            if self.outputs["POS"].due(fix.t_fix_s):
                out += format_pos(fix, self.params, utc_at_t0_s=self.utc_at_t0_s)
            if self.outputs["GGA"].due(fix.t_fix_s):
                out += format_gga(fix, self.params, self.utc_at_t0_s)
        return out

    def _corrected(self, fix: FixLike) -> FixLike:
        """Without fresh corrections an RTK-fixed solution degrades to float (mode 2)."""
        timeout = self.rtcm_timeout_s
        if timeout is None or fix.position_mode != MODE_RTK_FIXED:
            return fix
        last = self.last_rtcm_t_s
        if last is not None and fix.t_fix_s - last <= timeout:
            return fix
        return _Float(fix)

    def _command(self, line: bytes) -> bytes:
        try:
            body = _command_body(line)
        except NmeaError:
            return NAK
        f = body.split(",")
        if f[0] == "PASHS" and len(f) >= 2:
            return self._set(f[1], f[2:])
        if f[0] == "PASHQ" and len(f) >= 2:
            return self._query(f[1], f[2:])
        return NAK

    def _set(self, name: str, args: list[str]) -> bytes:
        if name == "NME" and len(args) in (3, 4):
            return self._nme(args)
        if name == "POP" and len(args) == 1 and args[0].isdigit():
            rate = int(args[0])
            if rate not in POP_RATES_HZ or rate > self.params.max_rate_hz:
                return NAK
            # POP resets the receiver and every output rate to its default (off).
            self.pop_hz = rate
            for o in self.outputs.values():
                o.interval_s, o.last_t = None, None
            self.resets += 1
            self.flash_writes += 1
            return ACK
        if name == "SPD" and len(args) == 2 and args[1].isdigit():
            code = int(args[1])
            limit = 15 if args[0] == "A" else 11
            if args[0] not in ("A", "B") or not 2 <= code <= limit:
                return NAK
            if args[0] == self.params.port:
                self.baud_code = code
            self.flash_writes += 1
            return ACK
        return NAK

    def _nme(self, args: list[str]) -> bytes:
        msg, port, state = args[0], args[1], args[2]
        if port not in ("A", "B", "C") or state not in ("ON", "OFF"):
            return NAK
        if msg == "ALL" and state == "OFF":
            if port == self.params.port:
                for o in self.outputs.values():
                    o.interval_s = None
            self.flash_writes += 1
            return ACK
        if msg not in self.outputs:
            return NAK  # RMC, VTG… are real but not emulated
        interval = 1.0
        if len(args) == 4:
            try:
                interval = float(args[3])
            except ValueError:
                return NAK
        allowed = any(math.isclose(interval, v) for v in NME_INTERVALS_S) or (
            interval >= 60 and interval % 60 == 0 and interval <= 960 * 60
        )
        if not allowed or interval < 1.0 / self.pop_hz - 1e-9:
            return NAK
        if port == self.params.port:
            o = self.outputs[msg]
            o.interval_s = interval if state == "ON" else None
            o.last_t = None
        self.flash_writes += 1
        return ACK

    def _query(self, name: str, args: list[str]) -> bytes:
        if name == "PRT":
            port = args[0] if args else self.params.port
            if port not in ("A", "B"):
                return NAK
            code = self.baud_code if port == self.params.port else 9
            return frame(f"PASHR,PRT,{port},{code}")
        if name == "POS" and self._last_fix is not None:
            return format_pos(self._last_fix, self.params, utc_at_t0_s=self.utc_at_t0_s)
        return NAK


def _command_body(line: bytes) -> str:
    """A host command: `*cc` is optional on input [M]; if present it must be right."""
    if b"*" in line:
        return split_checked(line)
    body = line[1:]
    if not body or any(b < 0x20 or b > 0x7E for b in body):
        raise NmeaError("bad command")
    return body.decode("ascii")


MODE_RTK_FIXED = 3
MODE_RTK_FLOAT = 2


@dataclass(frozen=True, slots=True)
class _Float:
    """A fix as the board reports it once corrections are stale: RTK float."""

    fix: FixLike

    @property
    def t_fix_s(self) -> float:
        return self.fix.t_fix_s

    @property
    def lat_deg(self) -> float:
        return self.fix.lat_deg

    @property
    def lon_deg(self) -> float:
        return self.fix.lon_deg

    @property
    def alt_m(self) -> float:
        return self.fix.alt_m

    @property
    def speed_mps(self) -> float:
        return self.fix.speed_mps

    @property
    def course_deg(self) -> float:
        return self.fix.course_deg

    @property
    def position_mode(self) -> int:
        return MODE_RTK_FLOAT

    @property
    def satellites(self) -> int:
        return self.fix.satellites


class GpsEmulator(PtyEmulator):
    """An MB100 on a pty: polls `source.pop_gps()` and writes what the board would write.

    Unplugged, the fixes are lost; replugged, the board kept its settings (a new pty behind the
    same symlink).

    The sentences carry true UTC: the fix's true time plus the epoch. `utc_at_t0_s`, when given,
    is asked for the epoch before each batch of fixes: the simulated robot's clock runs on the
    world's true time, so a robot clock offset from GPS time (and its steps) is put into the
    receiver's epoch instead (`altar.runtime.clock.gps_epoch_for`).
    """

    task_name = "mb100-emulator"

    def __init__(
        self,
        source: GpsSource,
        link_path: str | Path,
        params: Mb100Params | None = None,
        poll_s: float = 0.005,
        utc_at_t0_s: Callable[[], float] | None = None,
        rtcm_timeout_s: float | None = None,
        true_time_s: Callable[[], float] | None = None,
    ) -> None:
        super().__init__(link_path, poll_s)
        self.source = source
        #: The world's true time, when the board should date what it receives by it.
        self._true_time_s = true_time_s
        self.device = Mb100Device(params or Mb100Params(), rtcm_timeout_s=rtcm_timeout_s)
        self._utc_at_t0_s = utc_at_t0_s
        #: Fault switch: every RTK-fixed solution is reported as RTK float (mode 2).
        self.force_float = False

    def respond(self, data: bytes) -> bytes:
        t = self._true_time_s() if self._true_time_s is not None else None
        return self.device.receive(data, t)

    def produce(self) -> bytes:
        fixes = self.source.pop_gps()
        if not fixes:
            return b""
        if self._utc_at_t0_s is not None:
            self.device.utc_at_t0_s = self._utc_at_t0_s()
        if self.force_float:
            fixes = [_Float(f) if f.position_mode == MODE_RTK_FIXED else f for f in fixes]
        return self.device.fixes(fixes)
