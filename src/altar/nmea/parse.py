"""One complete line → one typed sentence, or NmeaError naming what is wrong.

Checksums are mandatory: a truncated line must never pass as a sentence. pynmeagps is not used
here (docs/sensors.md says why); the tests check these parsers against it.
"""

from __future__ import annotations

from collections.abc import Callable

from altar.nmea.checksum import sentence_checksum
from altar.nmea.errors import NmeaError, UnsupportedSentence
from altar.nmea.fields import KMH_MPS, KNOT_MPS, decimal, integer, latlon, letter, utc_date
from altar.nmea.fields import utc_time as _utc
from altar.nmea.ohpr import DEFAULT_LAYOUT, OhprLayout, parse_ohpr
from altar.nmea.sentences import Fix, Gga, Hdt, PashrPos, PashrReply, Rmc, Sentence, Vtg

_HEX = frozenset(b"0123456789ABCDEFabcdef")

_POS_FIX = {
    0: Fix.AUTONOMOUS,
    1: Fix.DIFFERENTIAL,
    2: Fix.RTK_FLOAT,
    3: Fix.RTK_FIXED,
    5: Fix.ESTIMATED,
}
# GGA quality 3 is a PPS fix (valid, not differential); 7 manual and 8 simulator are no fix.
_GGA_FIX = {
    0: Fix.NONE,
    1: Fix.AUTONOMOUS,
    2: Fix.DIFFERENTIAL,
    3: Fix.AUTONOMOUS,
    4: Fix.RTK_FIXED,
    5: Fix.RTK_FLOAT,
    6: Fix.ESTIMATED,
}
# NMEA 2.3+ mode letters of RMC and VTG (P precise counts as differential).
_MODE_FIX = {
    "A": Fix.AUTONOMOUS,
    "D": Fix.DIFFERENTIAL,
    "F": Fix.RTK_FLOAT,
    "R": Fix.RTK_FIXED,
    "E": Fix.ESTIMATED,
    "P": Fix.DIFFERENTIAL,
    "N": Fix.NONE,
    "M": Fix.NONE,
    "S": Fix.NONE,
}
_MODES = "".join(_MODE_FIX)


def split_checked(line: bytes) -> str:
    """Verify framing and checksum of `$…*CC`; return the text between `$` and `*`."""
    line = line.strip(b" \t\r\n")
    if not line.startswith(b"$"):
        raise NmeaError("does not start with '$'")
    star = line.rfind(b"*")
    if star < 0:
        raise NmeaError("no checksum ('*' missing: truncated?)")
    given = line[star + 1 :]
    if len(given) != 2 or not _HEX.issuperset(given):
        raise NmeaError(
            f"checksum {given.decode('ascii', 'backslashreplace')!r} is not two hex digits"
        )
    body = line[1:star]
    for b in body:
        if b < 0x20 or b > 0x7E:
            raise NmeaError(f"byte 0x{b:02X} is not printable ASCII")
    want = sentence_checksum(body)
    if int(given, 16) != want:
        raise NmeaError(f"checksum {given.decode('ascii').upper()} but the line sums to {want:02X}")
    return body.decode("ascii")


def parse_sentence(line: bytes, ohpr_layout: OhprLayout = DEFAULT_LAYOUT) -> Sentence:
    """Parse one `$…*CC` line (terminator optional). Raises NmeaError."""
    body = split_checked(line)
    return parse_body(body, ohpr_layout)


def parse_body(body: str, ohpr_layout: OhprLayout = DEFAULT_LAYOUT) -> Sentence:
    """Parse the checksum-verified text between `$` and `*`.

    Every failure is an NmeaError: the sentence classes validate themselves with ValueError
    (a latitude without a longitude, say), which is translated here so one bad line can never
    escape a decoder as another exception.
    """
    try:
        return _parse_body(body, ohpr_layout)
    except NmeaError:
        raise
    except ValueError as e:
        raise NmeaError(f"{body[:12]!r}: {e}") from None


def _parse_body(body: str, ohpr_layout: OhprLayout) -> Sentence:
    if body.startswith("OHPR "):
        return parse_ohpr(body, ohpr_layout)
    parts = body.split(",")
    address = parts[0]
    if address == "PASHR":
        if len(parts) < 2 or not parts[1]:
            raise NmeaError("PASHR without a message name")
        if parts[1] == "POS":
            return parse_pos(parts[2:])
        return PashrReply(parts[1], tuple(parts[2:]))
    if len(address) == 5 and address[0] != "P" and address.isalnum() and address.isupper():
        talker, kind = address[:2], address[2:]
        parser = _STANDARD.get(kind)
        if parser is not None:
            return parser(talker, parts[1:])
    raise UnsupportedSentence(f"unsupported sentence {address[:12]!r}")


def _count(name: str, fields: list[str], *allowed: int) -> None:
    if len(fields) not in allowed:
        want = " or ".join(str(n) for n in allowed)
        raise NmeaError(f"{name}: {len(fields)} fields, expected {want}")


def _unit(text: str, name: str, unit: str) -> None:
    if text not in ("", unit):
        raise NmeaError(f"{name}: unit {text!r} is not {unit!r}")


def _nonneg(value: float | None, name: str) -> float | None:
    if value is not None and value < 0:
        raise NmeaError(f"{name}: {value} is negative")
    return value


def _count_field(text: str, name: str) -> int | None:
    n = integer(text, name)
    if n is not None and n < 0:
        raise NmeaError(f"{name}: {n} is negative")
    return n


def parse_pos(f: list[str]) -> PashrPos:
    """The 17 fields after `PASHR,POS` (MB100 manual p.125–126)."""
    _count("PASHR,POS", f, 17)
    mode = integer(f[0], "POS position mode")
    lat = latlon(f[3], f[4], is_lat=True)
    lon = latlon(f[5], f[6], is_lat=False)
    speed_kn = _nonneg(decimal(f[10], "POS speed"), "POS speed")
    vv_dms = decimal(f[11], "POS vertical velocity")
    fix = Fix.NONE if lat is None or mode is None else _POS_FIX.get(mode, Fix.NONE)
    return PashrPos(
        mode=mode,
        fix=fix,
        satellites=_count_field(f[1], "POS satellites"),
        utc_s=_utc(f[2]),
        lat_deg=lat,
        lon_deg=lon,
        alt_ellipsoid_m=decimal(f[7], "POS altitude"),
        correction_age_s=_nonneg(decimal(f[8], "POS correction age"), "POS correction age"),
        course_deg=decimal(f[9], "POS course"),
        speed_mps=None if speed_kn is None else speed_kn * KNOT_MPS,
        vertical_speed_mps=None if vv_dms is None else vv_dms / 10.0,
        pdop=decimal(f[12], "POS PDOP"),
        hdop=decimal(f[13], "POS HDOP"),
        vdop=decimal(f[14], "POS VDOP"),
        tdop=decimal(f[15], "POS TDOP"),
        firmware=f[16] or None,
    )


def parse_gga(talker: str, f: list[str]) -> Gga:
    _count("GGA", f, 14)
    lat = latlon(f[1], f[2], is_lat=True)
    lon = latlon(f[3], f[4], is_lat=False)
    quality = integer(f[5], "GGA quality")
    _unit(f[9], "GGA altitude", "M")
    _unit(f[11], "GGA geoid separation", "M")
    fix = Fix.NONE if lat is None or quality is None else _GGA_FIX.get(quality, Fix.NONE)
    return Gga(
        talker=talker,
        utc_s=_utc(f[0]),
        lat_deg=lat,
        lon_deg=lon,
        quality=quality,
        fix=fix,
        satellites=_count_field(f[6], "GGA satellites"),
        hdop=decimal(f[7], "GGA HDOP"),
        alt_msl_m=decimal(f[8], "GGA altitude"),
        geoid_separation_m=decimal(f[10], "GGA geoid separation"),
        correction_age_s=_nonneg(decimal(f[12], "GGA correction age"), "GGA correction age"),
        station_id=f[13] or None,
    )


def parse_rmc(talker: str, f: list[str]) -> Rmc:
    _count("RMC", f, 11, 12, 13)
    status = letter(f[1], "RMC status", "AV")
    lat = latlon(f[2], f[3], is_lat=True)
    lon = latlon(f[4], f[5], is_lat=False)
    speed_kn = _nonneg(decimal(f[6], "RMC speed"), "RMC speed")
    var = decimal(f[9], "RMC magnetic variation")
    var_dir = letter(f[10], "RMC variation direction", "EW")
    if var is not None and var_dir is None:
        raise NmeaError("RMC: magnetic variation without E/W")
    mode = letter(f[11], "RMC mode", _MODES) if len(f) > 11 else None
    valid = status == "A"
    if not valid or lat is None:
        fix = Fix.NONE
    else:
        fix = Fix.AUTONOMOUS if mode is None else _MODE_FIX[mode]
    return Rmc(
        talker=talker,
        utc_s=_utc(f[0]),
        valid=valid,
        lat_deg=lat,
        lon_deg=lon,
        speed_mps=None if speed_kn is None else speed_kn * KNOT_MPS,
        course_deg=decimal(f[7], "RMC course"),
        date=utc_date(f[8]),
        magnetic_variation_deg=None if var is None else (-var if var_dir == "W" else var),
        mode=mode,
        fix=fix,
    )


def parse_vtg(talker: str, f: list[str]) -> Vtg:
    _count("VTG", f, 8, 9)
    for i, unit in ((1, "T"), (3, "M"), (5, "N"), (7, "K")):
        _unit(f[i], "VTG", unit)
    knots = _nonneg(decimal(f[4], "VTG speed (knots)"), "VTG speed")
    kmh = _nonneg(decimal(f[6], "VTG speed (km/h)"), "VTG speed")
    speed = knots * KNOT_MPS if knots is not None else (None if kmh is None else kmh * KMH_MPS)
    mode = letter(f[8], "VTG mode", _MODES) if len(f) > 8 else None
    fix = _MODE_FIX[mode] if mode is not None else Fix.NONE if speed is None else Fix.AUTONOMOUS
    return Vtg(
        talker=talker,
        course_deg=decimal(f[0], "VTG course"),
        course_magnetic_deg=decimal(f[2], "VTG magnetic course"),
        speed_mps=speed,
        mode=mode,
        fix=fix,
    )


def parse_hdt(talker: str, f: list[str]) -> Hdt:
    _count("HDT", f, 2)
    _unit(f[1], "HDT", "T")
    return Hdt(talker=talker, heading_deg=decimal(f[0], "HDT heading"))


_STANDARD: dict[str, Callable[[str, list[str]], Sentence]] = {
    "GGA": parse_gga,
    "RMC": parse_rmc,
    "VTG": parse_vtg,
    "HDT": parse_hdt,
}
