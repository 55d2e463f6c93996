"""Differential test: our parsers agree with pynmeagps on sentences both understand."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pynmeagps import NMEAReader

from altar.nmea import Gga, PashrPos, Rmc, frame, parse_sentence


def _ddmm(value: float, deg_digits: int, decimals: int) -> str:
    d = int(value)
    m = (value - d) * 60.0
    text = f"{d:0{deg_digits}d}{m:0{3 + decimals}.{decimals}f}"
    return text


@settings(max_examples=120, deadline=None)
@given(
    st.floats(min_value=0.0, max_value=89.99),
    st.floats(min_value=0.0, max_value=179.99),
    st.sampled_from("NS"),
    st.sampled_from("EW"),
    st.sampled_from([4, 5, 6, 7]),
    st.floats(min_value=0, max_value=99.9),
    st.floats(min_value=0, max_value=359.9),
)
def test_pos_and_gga_positions_agree(
    lat: float, lon: float, ns: str, ew: str, dec: int, sog: float, cog: float
) -> None:
    lat_t, lon_t = _ddmm(lat, 2, dec), _ddmm(lon, 3, dec)
    if lat_t[2:4] == "60" or lon_t[3:5] == "60":
        return  # rounding carried minutes to 60: not a valid field
    pos = frame(
        f"PASHR,POS,3,12,101010.50,{lat_t},{ns},{lon_t},{ew},45.936,0.4,{cog:05.1f},"
        f"{sog:07.3f},-000.003,1.7,0.9,1.4,0.9,Hp23"
    )
    gga = frame(f"GPGGA,101010.50,{lat_t},{ns},{lon_t},{ew},4,12,0.9,35.6,M,47.2,M,0.4,1000")
    rmc = frame(f"GPRMC,101010.50,A,{lat_t},{ns},{lon_t},{ew},{sog:.3f},{cog:.1f},120511,,,R")
    for line in (pos, gga, rmc):
        ours = parse_sentence(line)
        theirs = NMEAReader.parse(line)
        assert isinstance(ours, PashrPos | Gga | Rmc)
        # pynmeagps rounds to 10 decimals; we keep every digit
        assert ours.lat_deg == pytest.approx(theirs.lat, abs=2e-10)
        assert ours.lon_deg == pytest.approx(theirs.lon, abs=2e-10)
    ours_pos = parse_sentence(pos)
    assert isinstance(ours_pos, PashrPos)
    assert ours_pos.speed_mps == pytest.approx(NMEAReader.parse(pos).sog * 1852 / 3600)


def test_pynmeagps_rejects_the_os5000_checksum_we_accept() -> None:
    line = b"$OHPR 353.8,-42.43,98.58,-11514.75,0.027,-0.005,-1.034,*3F\r\n"
    with pytest.raises(Exception, match="checksum"):
        NMEAReader.parse(line)
