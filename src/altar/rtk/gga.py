"""A GGA sentence of the robot's position, for NTRIP casters (VRS) that want to know it."""

from __future__ import annotations

from altar.nmea import frame

#: ALTAR position mode → GGA quality (0 autonomous → 1 GPS, 1 → 2 DGPS, 2 float → 5, 3 → 4).
_QUALITY = {0: 1, 1: 2, 2: 5, 3: 4}


def _ddmm(value: float, deg_digits: int) -> str:
    v = abs(value)
    deg = int(v)
    minutes = (v - deg) * 60.0
    if round(minutes, 5) >= 60.0:
        deg, minutes = deg + 1, 0.0
    return f"{deg:0{deg_digits}d}{minutes:08.5f}"


def format_gga(lat_deg: float, lon_deg: float, mode: int, satellites: int, unix_s: float) -> bytes:
    day = unix_s % 86400.0
    h, rem = divmod(day, 3600.0)
    m, s = divmod(rem, 60.0)
    body = (
        f"GPGGA,{int(h):02d}{int(m):02d}{s:05.2f},"
        f"{_ddmm(lat_deg, 2)},{'N' if lat_deg >= 0 else 'S'},"
        f"{_ddmm(lon_deg, 3)},{'E' if lon_deg >= 0 else 'W'},"
        f"{_QUALITY.get(mode, 0)},{max(0, min(satellites, 99)):02d},1.0,0.000,M,0.000,M,,"
    )
    return frame(body)
