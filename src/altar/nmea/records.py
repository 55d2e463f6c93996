"""Sentences as JSON-ready dicts with the keys `altar nmea decode` prints (docs/sensors.md)."""

from __future__ import annotations

from typing import Any

from altar.nmea.fields import format_utc
from altar.nmea.ohpr import OhprLayout
from altar.nmea.sentences import (
    OHPR_ATTRIBUTES,
    Gga,
    Hdt,
    Ohpr,
    PashrPos,
    PashrReply,
    Rmc,
    Sentence,
    Vtg,
)


def _utc(seconds: float | None) -> str | None:
    return None if seconds is None else format_utc(seconds)


def to_record(s: Sentence, ohpr_layout: OhprLayout | None = None) -> dict[str, Any]:
    """One sentence → a flat dict: `type`, `talker` for standard sentences, SI-unit values.

    For OHPR, the fields of `ohpr_layout` are all present (None if empty); without a layout,
    the fields that have values.
    """
    if isinstance(s, PashrPos):
        return {
            "type": "PASHR_POS",
            "mode": s.mode,
            "fix": s.fix.value,
            "satellites": s.satellites,
            "utc": _utc(s.utc_s),
            "lat": s.lat_deg,
            "lon": s.lon_deg,
            "alt_m": s.alt_ellipsoid_m,
            "correction_age_s": s.correction_age_s,
            "course_deg": s.course_deg,
            "speed_mps": s.speed_mps,
            "vertical_speed_mps": s.vertical_speed_mps,
            "pdop": s.pdop,
            "hdop": s.hdop,
            "vdop": s.vdop,
            "tdop": s.tdop,
            "firmware": s.firmware,
        }
    if isinstance(s, Gga):
        return {
            "type": "GGA",
            "talker": s.talker,
            "utc": _utc(s.utc_s),
            "lat": s.lat_deg,
            "lon": s.lon_deg,
            "mode": s.quality,
            "fix": s.fix.value,
            "satellites": s.satellites,
            "hdop": s.hdop,
            "alt_m": s.alt_msl_m,
            "geoid_separation_m": s.geoid_separation_m,
            "correction_age_s": s.correction_age_s,
            "station_id": s.station_id,
        }
    if isinstance(s, Rmc):
        return {
            "type": "RMC",
            "talker": s.talker,
            "utc": _utc(s.utc_s),
            "date": s.date,
            "valid": s.valid,
            "lat": s.lat_deg,
            "lon": s.lon_deg,
            "speed_mps": s.speed_mps,
            "course_deg": s.course_deg,
            "magnetic_variation_deg": s.magnetic_variation_deg,
            "mode": s.mode,
            "fix": s.fix.value,
        }
    if isinstance(s, Vtg):
        return {
            "type": "VTG",
            "talker": s.talker,
            "course_deg": s.course_deg,
            "course_magnetic_deg": s.course_magnetic_deg,
            "speed_mps": s.speed_mps,
            "mode": s.mode,
            "fix": s.fix.value,
        }
    if isinstance(s, Hdt):
        return {"type": "HDT", "talker": s.talker, "heading_deg": s.heading_deg}
    if isinstance(s, Ohpr):
        rec: dict[str, Any] = {"type": "OHPR"}
        names = OHPR_ATTRIBUTES if ohpr_layout is None else ohpr_layout.attributes
        for name in names:
            value = getattr(s, name)
            if value is not None or ohpr_layout is not None:
                rec[name] = value
        return rec
    if isinstance(s, PashrReply):
        return {"type": f"PASHR_{s.name}", "fields": list(s.fields)}
    raise TypeError(f"not a sentence: {s!r}")
