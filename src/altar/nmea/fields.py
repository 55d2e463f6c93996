"""Field decoders shared by the sentence parsers. Empty field → None; bad text → NmeaError.

Every numeric field is read as a free-form decimal (the MB100 zero-pads and varies the number
of decimals: `045.936`, `-000.003`, 7-decimal minutes). Python's float() alone would also
accept `nan`, `1e5`, `1_0` and spaces, which no receiver writes, so a pattern guards it.
"""

from __future__ import annotations

import math
import re

from altar.nmea.errors import NmeaError

_DECIMAL = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)")
_INTEGER = re.compile(r"[+-]?\d+")
_LATLON = re.compile(r"(\d+)(\d\d(?:\.\d*)?)")
_TIME = re.compile(r"(\d\d)(\d\d)(\d\d(?:\.\d*)?)")
_DATE = re.compile(r"(\d\d)(\d\d)(\d\d)")

KNOT_MPS = 1852.0 / 3600.0  # 0.514444…: the international knot
KMH_MPS = 1.0 / 3.6


def decimal(text: str, name: str) -> float | None:
    """A signed decimal number, or None for an empty field."""
    if not text:
        return None
    if _DECIMAL.fullmatch(text) is None:
        raise NmeaError(f"{name}: {text!r} is not a decimal number")
    value = float(text)
    if math.isinf(value):
        raise NmeaError(f"{name}: {text[:20]!r}… is too large")
    return value


def integer(text: str, name: str) -> int | None:
    """A signed decimal integer, or None for an empty field."""
    if not text:
        return None
    if _INTEGER.fullmatch(text) is None:
        raise NmeaError(f"{name}: {text!r} is not an integer")
    return int(text)


def latlon(value: str, hemisphere: str, *, is_lat: bool) -> float | None:
    """`ddmm.mmm…` / `dddmm.mmm…` plus N/S or E/W → signed decimal degrees (None if empty).

    Degrees and minutes are split on the text, not by float arithmetic, so no digit of the
    minutes is lost (7-decimal minutes ≈ 0.2 mm).
    """
    name = "latitude" if is_lat else "longitude"
    if not value and not hemisphere:
        return None
    if not value or not hemisphere:
        raise NmeaError(f"{name}: value {value!r} and hemisphere {hemisphere!r} must both be set")
    m = _LATLON.fullmatch(value)
    if m is None:
        raise NmeaError(f"{name}: {value!r} is not ddmm.mmmm")
    degrees = int(m.group(1))
    minutes = float(m.group(2))
    if minutes >= 60.0:
        raise NmeaError(f"{name}: minutes {m.group(2)!r} ≥ 60 in {value!r}")
    limit = 90 if is_lat else 180
    result = degrees + minutes / 60.0
    if result > limit:
        raise NmeaError(f"{name}: {value!r} is beyond {limit}°")
    signs = ("N", "S") if is_lat else ("E", "W")
    if hemisphere not in signs:
        raise NmeaError(f"{name}: hemisphere {hemisphere!r} is not {signs[0]} or {signs[1]}")
    return -result if hemisphere == signs[1] else result


def utc_time(text: str) -> float | None:
    """`hhmmss.ss` → seconds since UTC midnight (None if empty); 60 s allowed (leap second)."""
    if not text:
        return None
    m = _TIME.fullmatch(text)
    if m is None:
        raise NmeaError(f"UTC time: {text!r} is not hhmmss.ss")
    h, mi, s = int(m.group(1)), int(m.group(2)), float(m.group(3))
    if h > 23 or mi > 59 or s >= 61.0:
        raise NmeaError(f"UTC time: {text!r} is out of range")
    return h * 3600.0 + mi * 60.0 + s


def utc_date(text: str) -> str | None:
    """`ddmmyy` → ISO `yyyy-mm-dd` (None if empty); years 80–99 are 19xx, else 20xx."""
    if not text:
        return None
    m = _DATE.fullmatch(text)
    if m is None:
        raise NmeaError(f"date: {text!r} is not ddmmyy")
    d, mo, y = int(m.group(1)), int(m.group(2)), int(m.group(3))
    if not (1 <= d <= 31 and 1 <= mo <= 12):
        raise NmeaError(f"date: {text!r} is out of range")
    return f"{1900 + y if y >= 80 else 2000 + y:04d}-{mo:02d}-{d:02d}"


def letter(text: str, name: str, allowed: str) -> str | None:
    """One letter out of `allowed`, or None for an empty field."""
    if not text:
        return None
    if len(text) != 1 or text not in allowed:
        raise NmeaError(f"{name}: {text!r} is not one of {', '.join(allowed)}")
    return text


def format_utc(seconds: float) -> str:
    """Seconds since midnight → `HH:MM:SS.sss`."""
    ms = round(seconds * 1000.0)
    h, rem = divmod(ms, 3_600_000)
    mi, rem = divmod(rem, 60_000)
    return f"{h:02d}:{mi:02d}:{rem / 1000.0:06.3f}"
