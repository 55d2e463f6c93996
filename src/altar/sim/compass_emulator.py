"""OceanServer OS5000 emulator: the world's compass readings as the bytes the compass writes.

`Os5000Device` is the compass's behaviour, sans-IO. Output: `$OHPR` (format 2, the project's
choice) with the fields of the `X` mask, or `$C` (1), `$HCHDT` (4) or bare CSV (8). The raw
Mx/My come from the reported heading through the *inverse* of a hard/soft-iron distortion, so
the worksheets' calibration (table 6.6 by default) recovers that heading; the heading already
carries the world's bias, mounting misalignment, noise and degauss deviation. Input: the ESC
dialogue of the manual (p.12): `ESC <letter>` → `CMD:<letter>`, the current value, a prompt;
digits and SPACE/ENTER → `Flash Write`; ESC aborts. Output pauses while a dialogue is open.
`CompassEmulator` puts it on a pty and feeds it from anything with `pop_compass()`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

from altar.estimation.magnetometer import WORKSHEET_IRON, IronCalibration
from altar.nmea import frame
from altar.nmea.ohpr import OhprLayout
from altar.sim.pty_link import PtyEmulator

ESC = 0x1B
#: Baud codes of `ESC B` [M p.16]; they differ from the Ashtech codes.
BAUD_CODES = {0: 4800, 1: 9600, 2: 14400, 3: 19200, 4: 38400, 5: 57600, 6: 115200}

# Value commands: letter → (prompt, low, high). The `*` prompt is the manual's screenshot;
# the others follow its pattern (their exact wording is not documented).
_VALUES: dict[str, tuple[str, int, int]] = {
    "*": ("Output Sentences (0..127)", 0, 127),
    "X": ("Output Fields (0..8191)", 1, 8191),
    "R": ("Output Rate (-100..40)", -100, 40),
    "B": ("Baud Rate (0..6)", 0, 6),
    "Q": ("Declination x10 (-1800..1800)", -1800, 1800),
    "S": ("Set-Reset Rate (0..1000)", 0, 1000),
    "D": ("Decimation (1..9)", 1, 9),
    "A": ("Averaging (1..100)", 1, 100),
}


class ReadingLike(Protocol):
    @property
    def t_s(self) -> float: ...
    @property
    def heading_deg(self) -> float: ...


class CompassSource(Protocol):
    def pop_compass(self) -> Sequence[ReadingLike]: ...


@dataclass(frozen=True, slots=True)
class Os5000Params:
    """The compass's flash at power-on, and the distortion of its raw magnetometer axes."""

    output_format: int = 2  # $OHPR
    mask: int = 65  # heading, Mx, My, Mz
    rate: int = 20  # sentences per second (negative: one every |n| s)
    baud_code: int = 3  # 19 200 Bd
    iron: IronCalibration = WORKSHEET_IRON  # the distortion; its calibration undoes it
    field_radius: float = 100.0  # |calibrated (Mx, My)|, the worksheet's circle
    mz: float = -275.0  # vertical field, same units (≈70° inclination at Aalborg)
    mirrored: bool = False  # a sign-flipped Y axis (what the mirror check must catch)
    firmware: str = "1.6"

    def __post_init__(self) -> None:
        if self.output_format not in (1, 2, 4, 8):
            raise ValueError(f"output format {self.output_format} is not 1, 2, 4 or 8")
        OhprLayout(self.mask)
        if not -100 <= self.rate <= 40:
            raise ValueError(f"rate {self.rate} is outside −100..40")
        if self.baud_code not in BAUD_CODES:
            raise ValueError(f"baud code {self.baud_code} is not one of {sorted(BAUD_CODES)}")


@dataclass(slots=True)
class Os5000Device:
    """The compass's behaviour, without I/O. Mutable: it is the device's state."""

    params: Os5000Params = field(default_factory=Os5000Params)
    values: dict[str, int] = field(default_factory=dict)
    baud_active: int = 3  # the baud in use; `B` changes only the stored one until power cycle
    flash_writes: int = 0
    _cmd: str | None = None  # letter of the open dialogue
    _typed: str = ""
    _esc: bool = False
    _last_t: float | None = None

    def __post_init__(self) -> None:
        p = self.params
        self.values = {
            "*": p.output_format,
            "X": p.mask,
            "R": p.rate,
            "B": p.baud_code,
            "Q": 0,
            "S": 20,
            "D": 3,
            "A": 1,
        }
        self.baud_active = p.baud_code

    @property
    def in_dialogue(self) -> bool:
        return self._cmd is not None

    def power_cycle(self) -> None:
        """Off and on: the stored baud takes effect; any open dialogue is gone."""
        self.baud_active = self.values["B"]
        self._cmd, self._typed, self._esc = None, "", False

    def receive(self, data: bytes) -> bytes:
        out = b""
        for byte in data:
            out += self._byte(byte)
        return out

    def _byte(self, b: int) -> bytes:
        if b == ESC:
            if self._cmd is not None:  # ESC inside a dialogue leaves it, writing nothing
                self._cmd, self._typed, self._esc = None, "", False
                return b"\r\n"
            self._esc = True
            return b""
        if self._esc:
            self._esc = False
            letter = chr(b)
            if letter in _VALUES:
                self._cmd = letter
                prompt = _VALUES[letter][0]
                return (
                    f"CMD:{letter}\r\n{prompt}={self.values[letter]}\r\nValue and Enter, or Esc\r\n"
                ).encode()
            if letter == "V":
                return f"CMD:V\r\nOS5000 firmware {self.params.firmware}\r\n".encode()
            return f"CMD:{letter}\r\n".encode() if letter.isprintable() else b""
        if self._cmd is None:
            return b""  # stray bytes are ignored
        ch = chr(b)
        if ch in " \r\n":
            return self._accept()
        if ch.isdigit() or (ch == "-" and not self._typed):
            self._typed += ch
            return ch.encode()  # typed characters are echoed
        return b""

    def _accept(self) -> bytes:
        letter, typed = self._cmd, self._typed
        assert letter is not None
        self._cmd, self._typed = None, ""
        if not typed or typed == "-":
            return b"\r\n"
        value = int(typed)
        _, low, high = _VALUES[letter]
        valid = low <= value <= high
        if letter == "X":
            try:
                OhprLayout(value)
            except ValueError:
                valid = False
        if letter == "*" and value not in (1, 2, 4, 8):
            valid = False
        if not valid:
            return b"\r\nValue out of range\r\n"
        self.values[letter] = value
        self.flash_writes += 1
        return b"\r\nFlash Write\r\n"

    def interval_s(self) -> float | None:
        rate = self.values["R"]
        return None if rate == 0 else (1.0 / rate if rate > 0 else float(-rate))

    def readings(self, readings: Sequence[ReadingLike]) -> bytes:
        """New readings → sentences at the programmed rate (none while a dialogue is open)."""
        out = b""
        interval = self.interval_s()
        for r in readings:
            if self.in_dialogue or interval is None:
                continue
            if self._last_t is not None and r.t_s - self._last_t < interval - 1e-6:
                continue
            self._last_t = r.t_s
            out += self.sentence(r.heading_deg)
        return out

    def raw_field(self, heading_deg: float) -> tuple[float, float]:
        """Raw (Mx, My) that the worksheet chain turns back into `heading_deg`."""
        a = math.radians(heading_deg)
        x, y = self.params.field_radius * math.cos(a), self.params.field_radius * math.sin(a)
        if self.params.mirrored:
            y = -y
        return self.params.iron.invert(x, y)

    def sentence(self, heading_deg: float) -> bytes:
        heading = round(heading_deg % 360.0, 1) % 360.0
        mx, my = self.raw_field(heading_deg)
        mz = self.params.mz
        values = {
            "heading_deg": f"{heading:.1f}",
            "pitch_deg": "0.0",
            "roll_deg": "0.0",
            "temperature_c": "25.0",
            "depth_ft": "0.0",
            "mag_length": f"{math.sqrt(mx * mx + my * my + mz * mz):.2f}",
            "mx": f"{mx:.2f}",
            "my": f"{my:.2f}",
            "mz": f"{mz:.2f}",
            "accel_length_g": "1.000",
            "ax_g": "0.000",
            "ay_g": "0.000",
            "az_g": "1.000",
            "gyro_x": "0.0",
            "gyro_y": "0.0",
        }
        fmt = self.values["*"]
        if fmt == 4:
            return frame(f"HCHDT,{heading:.1f},T")
        fields = [values[a] for a in OhprLayout(self.values["X"]).attributes]
        if fmt == 2:
            return frame("OHPR " + ",".join(fields) + ",")
        if fmt == 8:
            return (",".join(fields) + "\r\n").encode()
        tags = {
            "heading_deg": "C",
            "pitch_deg": "P",
            "roll_deg": "R",
            "temperature_c": "T",
            "depth_ft": "D",
            "mx": "Mx",
            "my": "My",
            "mz": "Mz",
            "ax_g": "Ax",
            "ay_g": "Ay",
            "az_g": "Az",
        }
        attrs = OhprLayout(self.values["X"]).attributes
        return frame("".join(tags[a] + values[a] for a in attrs if a in tags))


class CompassEmulator(PtyEmulator):
    """An OS5000 on a pty: polls `source.pop_compass()` and writes what the compass would."""

    task_name = "os5000-emulator"

    def __init__(
        self,
        source: CompassSource,
        link_path: str | Path,
        params: Os5000Params | None = None,
        poll_s: float = 0.005,
    ) -> None:
        super().__init__(link_path, poll_s)
        self.source = source
        self.device = Os5000Device(params or Os5000Params())

    def replug(self) -> None:
        """Back on a new pty; replugging USB power-cycles the compass."""
        self.device.power_cycle()
        super().replug()

    def respond(self, data: bytes) -> bytes:
        return self.device.receive(data)

    def produce(self) -> bytes:
        readings = self.source.pop_compass()
        return self.device.readings(readings) if readings else b""
