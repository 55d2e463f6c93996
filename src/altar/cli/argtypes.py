"""argparse `type=` functions shared by the subcommands: each names the bad value and the domain.

argparse turns an `ArgumentTypeError` into one line, `altar CMD: argument --opt: <message>`,
and exit status 2; checking here, while parsing, means no command starts on a value it cannot use.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from pathlib import Path

#: TCP/UDP port numbers. Port 0 means "any free port" and only makes sense where we listen.
MAX_PORT = 65535


def _number(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None


def _integer(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None


def _integer_or_none(text: str) -> int | None:
    try:
        return int(text)
    except ValueError:
        return None


def _shown(value: float) -> str:
    """A bound as people write it: 1000000, not 1e+06."""
    value = float(value)
    return str(int(value)) if value.is_integer() and abs(value) < 1e15 else f"{value:g}"


def positive_float(text: str) -> float:
    """A finite number > 0 (a time scale, a width, a duration)."""
    value = _number(text)
    if not (math.isfinite(value) and value > 0.0):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number > 0")
    return value


def non_negative_float(text: str) -> float:
    value = _number(text)
    if not (math.isfinite(value) and value >= 0.0):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number ≥ 0")
    return value


def positive_int(text: str) -> int:
    value = _integer(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer ≥ 1")
    return value


def float_in(lo: float, hi: float, what: str = "") -> Callable[[str], float]:
    """A finite number in [lo, hi]; `what` names the quantity and its unit in the message."""
    label = f" ({what})" if what else ""

    def check(text: str) -> float:
        value = _number(text)
        if not (math.isfinite(value) and lo <= value <= hi):
            raise argparse.ArgumentTypeError(
                f"{text!r} is not in [{_shown(lo)}, {_shown(hi)}]{label}"
            )
        return value

    check.__name__ = f"number in [{_shown(lo)}, {_shown(hi)}]"
    check.bounds = (lo, hi)  # type: ignore[attr-defined]  # for the bad-input tests
    return check


def int_in(lo: int, hi: int, what: str = "") -> Callable[[str], int]:
    """An integer in lo..hi."""
    label = f" ({what})" if what else ""

    def check(text: str) -> int:
        value = _integer(text)
        if not lo <= value <= hi:
            raise argparse.ArgumentTypeError(f"{text!r} is not in {lo}..{hi}{label}")
        return value

    check.__name__ = f"integer in {lo}..{hi}"
    check.bounds = (lo, hi)  # type: ignore[attr-defined]
    return check


def port(text: str) -> int:
    """A port to connect to: 1..65535."""
    value = _integer_or_none(text)
    if value is None or not 1 <= value <= MAX_PORT:
        raise argparse.ArgumentTypeError(f"{text!r} is not a port number (1..{MAX_PORT})")
    return value


port.bounds = (1, MAX_PORT)  # type: ignore[attr-defined]


def listen_port(text: str) -> int:
    """A port to listen on: 0 (any free port) .. 65535."""
    value = _integer_or_none(text)
    if value is None or not 0 <= value <= MAX_PORT:
        raise argparse.ArgumentTypeError(
            f"{text!r} is not a port number (0..{MAX_PORT}; 0 = any free port)"
        )
    return value


listen_port.bounds = (0, MAX_PORT)  # type: ignore[attr-defined]


def seconds(text: str) -> float:
    """A timeout or period in seconds: finite and > 0 (0 would time out at once)."""
    value = _number(text)
    if not (math.isfinite(value) and value > 0.0):
        raise argparse.ArgumentTypeError(f"{text!r} is not a number of seconds > 0")
    return value


def _host_and_port(text: str, lo: int, what: str) -> tuple[str, int]:
    host, sep, port_text = text.rpartition(":")
    host = host.strip("[]")  # [::1]:7310
    if not sep or not host or not port_text.isdigit() or not lo <= int(port_text) <= MAX_PORT:
        raise argparse.ArgumentTypeError(f"{text!r} is not HOST:PORT ({what})")
    return host, int(port_text)


def address(text: str) -> tuple[str, int]:
    """HOST:PORT to connect to (IPv6 in brackets), port 1..65535."""
    return _host_and_port(text, 1, f"port 1..{MAX_PORT}")


def listen_address(text: str) -> tuple[str, int]:
    """HOST:PORT to listen on, port 0 (any free port) .. 65535."""
    return _host_and_port(text, 0, f"port 0..{MAX_PORT}, 0 = any free port")


#: Where ALTAR works: the UTM domain (the protocol's and altar.geo's).
UTM_LAT_RANGE_DEG = (-80.0, 84.0)


def lat_lon(text: str) -> tuple[float, float]:
    """LAT,LON in decimal degrees, inside the UTM domain."""
    try:
        lat, lon = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not LAT,LON (decimal degrees)") from None
    lo, hi = UTM_LAT_RANGE_DEG
    if not (lo <= lat <= hi and -180.0 <= lon <= 180.0):  # False for NaN too
        raise argparse.ArgumentTypeError(
            f"{text!r} is outside latitude [{_shown(lo)}, {_shown(hi)}], longitude [-180, 180]"
        )
    return lat, lon


def existing_file(text: str) -> str:
    """A file that is read at start: it must exist and be a regular file."""
    if not Path(text).is_file():
        why = "is a directory" if Path(text).is_dir() else "does not exist"
        raise argparse.ArgumentTypeError(f"{text!r} {why}; a file is needed")
    return text


def output_file(text: str) -> str:
    """A file that will be written: not a directory, in a directory that exists. Checked before
    any work, so a long run does not end in a file that cannot be written."""
    p = Path(text)
    if p.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r} is a directory; give a file name")
    if not p.parent.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r}: there is no directory {str(p.parent)!r}")
    return text


def directory(text: str) -> str:
    """A directory that is used or created (with its parents): neither it nor the nearest
    existing parent may be something else than a directory."""
    p = Path(text)
    if p.exists() and not p.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r} exists and is not a directory")
    parent = next((q for q in p.parents if q.exists()), None)
    if parent is not None and not parent.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r}: {str(parent)!r} is not a directory")
    return text


def any_float(text: str) -> float:
    """Any number, NaN and ±inf included, passed on as given: for the values the dummy MCC
    sends to the robot, whose own answers (0x01 malformed, 0x03 out of range) are what a test of
    the robot wants to see. Only text that is no number is refused here."""
    return _number(text)
