"""A scenario's `[faults]`: device faults scheduled on the robot clock (docs/simulation.md).

Parsed strictly, like the rest of the scenario: an unknown device, kind or key, or a value out of
range, is an error naming `faults.<device>[i].<key>`. The byte-level path (`altar world`, the
simulated `altar robot`) injects every kind through the emulators; `altar sim`, which has no
bytes, applies only those with a meaning for measurements (`MEASUREMENT_KINDS`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

#: Every kind of fault, per device.
KINDS: dict[str, tuple[str, ...]] = {
    # unplug: the pty closes (the symlink vanishes); silence: the port stays, nothing comes;
    # garbage: bytes with no valid sentence; float: the fixes fall to RTK float (mode 2).
    "gps": ("unplug", "silence", "garbage", "float"),
    "compass": ("unplug", "silence", "garbage"),
    # loss / duplicate / reorder: each datagram with probability pct %; delay: each datagram
    # delay_s late; reboot: the base powers off for for_s and boots afresh (subscriptions,
    # odometry and watchdog reset), on the same address.
    "base": ("loss", "delay", "duplicate", "reorder", "reboot"),
}
#: Which way a base UDP fault acts.
DIRECTIONS = ("both", "to_base", "from_base")
#: What `altar sim` (measurement level) can apply: silences, and the base feedback lost.
MEASUREMENT_KINDS: dict[str, tuple[str, ...]] = {
    "gps": ("silence",),
    "compass": ("silence",),
    "base": ("loss",),
}
_KEYS = {"kind", "at_s", "for_s", "every_s", "pct", "delay_s", "direction"}


class FaultError(ValueError):
    """A bad `[faults]` entry: `key` is its full name (faults.base[1].pct)."""

    def __init__(self, key: str, problem: str) -> None:
        super().__init__(f"{key}: {problem}")
        self.key = key
        self.problem = problem


@dataclass(frozen=True, slots=True)
class Fault:
    """One fault of `device`, active for robot times in [at_s, at_s + for_s), and again every
    `every_s` after that when it is given (a periodic fault, for soaks)."""

    device: str
    kind: str
    at_s: float
    for_s: float
    #: loss, duplicate, reorder: the probability per datagram (%).
    pct: float = 0.0
    #: delay: how late each datagram goes (s).
    delay_s: float = 0.0
    direction: str = "both"
    #: Its index in the file's list (for messages).
    index: int = 0
    #: Repeat period (s); None: once.
    every_s: float | None = None

    @property
    def end_s(self) -> float:
        """The end of its first occurrence."""
        return self.at_s + self.for_s

    @property
    def name(self) -> str:
        return f"faults.{self.device}[{self.index}]"

    def active(self, t_s: float) -> bool:
        if t_s < self.at_s:
            return False
        if self.every_s is None:
            return t_s < self.end_s
        return (t_s - self.at_s) % self.every_s < self.for_s

    def describe(self) -> str:
        what = f"{self.device} {self.kind}"
        if self.kind in ("loss", "duplicate", "reorder"):
            what += f" {self.pct:g} %"
        if self.kind == "delay":
            what += f" {self.delay_s:g} s"
        if self.device == "base" and self.kind != "reboot" and self.direction != "both":
            what += f" ({self.direction.replace('_', ' ')})"
        every = "" if self.every_s is None else f", every {self.every_s:g} s"
        return f"{what} at {self.at_s:g} s for {self.for_s:g} s{every}"


@dataclass(frozen=True, slots=True)
class Faults:
    """Every scheduled fault, in file order per device."""

    gps: tuple[Fault, ...] = ()
    compass: tuple[Fault, ...] = ()
    base: tuple[Fault, ...] = ()

    @property
    def all(self) -> tuple[Fault, ...]:
        return (*self.gps, *self.compass, *self.base)

    def __bool__(self) -> bool:
        return bool(self.all)

    def active(self, device: str, kind: str, t_s: float) -> tuple[Fault, ...]:
        return tuple(f for f in getattr(self, device) if f.kind == kind and f.active(t_s))

    def measurement_level(self) -> Faults:
        """The faults `altar sim` can apply; FaultError naming the first one it cannot."""
        for f in self.all:
            ok = f.kind in MEASUREMENT_KINDS[f.device]
            if ok and f.device == "base":
                ok = f.pct == 100.0 and f.direction in ("both", "from_base")
            if not ok:
                raise FaultError(
                    f"{f.name}.kind",
                    f"{f.describe()} needs the byte-level devices (altar robot or altar world); "
                    "altar sim applies only gps and compass silence and the base's feedback lost "
                    '(kind = "loss", pct = 100, direction "both" or "from_base")',
                )
        return self


def _number(
    value: Any, key: str, check: Callable[[float], bool] | None = None, what: str = ""
) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise FaultError(key, f"must be a number, got {value!r}")
    x = float(value)
    if not math.isfinite(x):
        raise FaultError(key, f"must be finite, got {value!r}")
    if check is not None and not check(x):
        raise FaultError(key, f"must be {what}, got {value!r}")
    return x


def parse_faults(data: Any) -> Faults:
    """`[faults]` (a table of device → list of tables) into Faults; raises FaultError."""
    if not isinstance(data, Mapping):
        raise FaultError("faults", f"must be a table, got {data!r}")
    out: dict[str, tuple[Fault, ...]] = {}
    for device, entries in data.items():
        if device not in KINDS:
            raise FaultError(
                f"faults.{device}", f"unknown device (allowed: {', '.join(sorted(KINDS))})"
            )
        if not isinstance(entries, list):
            raise FaultError(f"faults.{device}", f"must be a list of tables, got {entries!r}")
        out[device] = tuple(_fault(device, i, e) for i, e in enumerate(entries))
    return Faults(**out)


def _fault(device: str, i: int, entry: Any) -> Fault:
    name = f"faults.{device}[{i}]"
    if not isinstance(entry, Mapping):
        raise FaultError(name, f"must be a table, got {entry!r}")
    for k in entry:
        if k not in _KEYS:
            raise FaultError(f"{name}.{k}", f"unknown key (allowed: {', '.join(sorted(_KEYS))})")
    for k in ("kind", "at_s", "for_s"):
        if k not in entry:
            raise FaultError(f"{name}.{k}", "missing")
    kind = entry["kind"]
    if kind not in KINDS[device]:
        raise FaultError(f"{name}.kind", f"must be one of {', '.join(KINDS[device])}, got {kind!r}")
    at = _number(entry["at_s"], f"{name}.at_s", lambda v: v >= 0.0, "≥ 0 (robot seconds)")
    dur = _number(entry["for_s"], f"{name}.for_s", lambda v: v > 0.0, "> 0 s")
    pct, delay, direction = 0.0, 0.0, "both"
    every: float | None = None
    if "every_s" in entry:
        every = _number(
            entry["every_s"], f"{name}.every_s", lambda v: v > dur, f"> for_s ({dur:g} s)"
        )
    needs = {"loss": "pct", "duplicate": "pct", "reorder": "pct", "delay": "delay_s"}
    wanted = needs.get(kind) if device == "base" else None
    for k in ("pct", "delay_s", "direction"):
        allowed = k == wanted or (k == "direction" and device == "base" and kind != "reboot")
        if k in entry and not allowed:
            raise FaultError(f"{name}.{k}", f'has no meaning for {device} kind "{kind}"')
    if wanted is not None and wanted not in entry:
        raise FaultError(f"{name}.{wanted}", f'missing (kind "{kind}" needs it)')
    if "pct" in entry:
        pct = _number(entry["pct"], f"{name}.pct", lambda v: 0.0 < v <= 100.0, "in (0, 100] %")
    if "delay_s" in entry:
        delay = _number(
            entry["delay_s"], f"{name}.delay_s", lambda v: 0.0 < v <= 10.0, "in (0, 10] s"
        )
    if "direction" in entry:
        direction = entry["direction"]
        if direction not in DIRECTIONS:
            raise FaultError(
                f"{name}.direction", f"must be one of {', '.join(DIRECTIONS)}, got {direction!r}"
            )
    return Fault(device, str(kind), at, dur, pct, delay, str(direction), i, every)


__all__ = [
    "DIRECTIONS",
    "KINDS",
    "MEASUREMENT_KINDS",
    "Fault",
    "FaultError",
    "Faults",
    "parse_faults",
]
