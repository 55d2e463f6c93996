"""Parsers replayed on the real lines of the device notes (tests/data), plus the bad cases."""

from __future__ import annotations

from pathlib import Path

import pytest

from altar.nmea import (
    Fix,
    Gga,
    Hdt,
    NmeaError,
    Ohpr,
    OhprLayout,
    PashrPos,
    PashrReply,
    Rmc,
    UnsupportedSentence,
    Vtg,
    frame,
    ohpr_checksum,
    parse_sentence,
    xor_checksum,
)

DATA = Path(__file__).parents[1] / "data"
KNOT = 1852.0 / 3600.0

POS_MANUAL = (
    b"$PASHR,POS,3,10,151858.00,4717.960848,N,00130.499487,W,82.972,,0.0,0.0,-0.0,"
    b"2.0,1.1,1.7,1.3,G010*49"
)
POS_ROBUROC = (
    b"$PASHR,POS,2,10,100835.35,5700.9160300,N,00959.1047863,E,045.936,0.4,000.0,000.009,"
    b"-000.003,1.7,0.9,1.4,0.9,Hp23*04"
)
GGA_MANUAL = b"$GPGGA,131745.00,4717.960847,N,00130.499476,W,4,10,0.8,35.655,M,47.290,M,3.0,1000*61"
VTG_MANUAL = b"$GPVTG,128.00,T,129.92,M,0.17,N,0.31,K,A*2D"
OHPR_ROBUROC = b"$OHPR 353.8,-42.43,98.58,-11514.75,0.027,-0.005,-1.034,*3F"
OHPR_MANUAL = b"$OHPR 212.4,2.5,-14.0,28.4,107971.90,-79328.18,173.28,0.045,-0.245,0.978,*28"


def test_capture_files_hold_the_note_lines() -> None:
    lines = (DATA / "mb100_manual_and_roburoc4.nmea").read_bytes().split(b"\r\n")
    assert POS_MANUAL in lines and POS_ROBUROC in lines and GGA_MANUAL in lines
    assert (DATA / "os5000_roburoc4_mask321.nmea").read_bytes() == OHPR_ROBUROC + b"\r\n"


def test_pos_manual_example() -> None:
    s = parse_sentence(POS_MANUAL)
    assert isinstance(s, PashrPos)
    assert s.mode == 3 and s.fix is Fix.RTK_FIXED and s.satellites == 10
    assert s.utc_s == pytest.approx(15 * 3600 + 18 * 60 + 58.0)
    assert s.lat_deg == pytest.approx(47 + 17.960848 / 60, abs=1e-12)
    assert s.lon_deg == pytest.approx(-(1 + 30.499487 / 60), abs=1e-12)
    assert s.alt_ellipsoid_m == 82.972
    assert s.correction_age_s is None  # empty field even in RTK fixed
    assert s.course_deg == 0.0 and s.speed_mps == 0.0
    assert (s.pdop, s.hdop, s.vdop, s.tdop) == (2.0, 1.1, 1.7, 1.3)
    assert s.firmware == "G010"


def test_pos_real_capture_free_form_decimals() -> None:
    s = parse_sentence(POS_ROBUROC)
    assert isinstance(s, PashrPos)
    assert s.mode == 2 and s.fix is Fix.RTK_FLOAT
    # 7-decimal minutes, exact to well below 1e-9 degrees
    assert abs(s.lat_deg - (57 + 0.9160300 / 60)) < 1e-12  # type: ignore[operator]
    assert abs(s.lon_deg - (9 + 59.1047863 / 60)) < 1e-12  # type: ignore[operator]
    assert s.alt_ellipsoid_m == 45.936
    assert s.correction_age_s == 0.4
    assert s.speed_mps == pytest.approx(0.009 * KNOT)  # knots → m/s
    assert s.vertical_speed_mps == pytest.approx(-0.0003)  # dm/s → m/s
    assert s.firmware == "Hp23"


@pytest.mark.parametrize(
    ("mode", "fix"),
    [
        ("0", Fix.AUTONOMOUS),
        ("1", Fix.DIFFERENTIAL),
        ("2", Fix.RTK_FLOAT),
        ("3", Fix.RTK_FIXED),
        ("5", Fix.ESTIMATED),
        ("4", Fix.NONE),
        ("", Fix.NONE),
    ],
)
def test_pos_modes_normalised(mode: str, fix: Fix) -> None:
    body = POS_MANUAL[1:-3].decode().replace("POS,3,", f"POS,{mode},")
    s = parse_sentence(frame(body))
    assert isinstance(s, PashrPos) and s.fix is fix
    assert s.mode == (int(mode) if mode else None)


def test_pos_without_position_is_no_fix() -> None:
    s = parse_sentence(frame("PASHR,POS,0,3,151858.00,,,,,,,,,,,,,,"))
    assert isinstance(s, PashrPos)
    assert s.lat_deg is None and s.lon_deg is None and s.fix is Fix.NONE and s.firmware is None


def test_gga_manual_example() -> None:
    s = parse_sentence(GGA_MANUAL)
    assert isinstance(s, Gga)
    assert s.talker == "GP" and s.quality == 4 and s.fix is Fix.RTK_FIXED
    assert s.lat_deg == pytest.approx(47 + 17.960847 / 60, abs=1e-12)
    assert s.lon_deg == pytest.approx(-(1 + 30.499476 / 60), abs=1e-12)
    assert (s.satellites, s.hdop, s.alt_msl_m, s.geoid_separation_m) == (10, 0.8, 35.655, 47.29)
    assert s.correction_age_s == 3.0 and s.station_id == "1000"


def test_gga_float_and_no_fix() -> None:
    s = parse_sentence(
        frame("GNGGA,131745.00,4717.960847,N,00130.499476,W,5,10,0.8,35.655,M,47.290,M,,")
    )
    assert isinstance(s, Gga) and s.talker == "GN" and s.fix is Fix.RTK_FLOAT
    empty = parse_sentence(frame("GPGGA,131745.00,,,,,0,00,,,M,,M,,"))
    assert isinstance(empty, Gga) and empty.fix is Fix.NONE and empty.lat_deg is None


def test_vtg_manual_example() -> None:
    s = parse_sentence(VTG_MANUAL)
    assert isinstance(s, Vtg)
    assert s.course_deg == 128.0 and s.course_magnetic_deg == 129.92
    assert s.speed_mps == pytest.approx(0.17 * KNOT) and s.mode == "A"


def test_rmc() -> None:
    s = parse_sentence(
        frame("GPRMC,131745.00,A,4717.960847,N,00130.499476,W,3.89,128.0,120511,1.2,W,R")
    )
    assert isinstance(s, Rmc)
    assert s.valid and s.fix is Fix.RTK_FIXED and s.mode == "R"
    assert s.speed_mps == pytest.approx(3.89 * KNOT) and s.course_deg == 128.0
    assert s.date == "2011-05-12" and s.magnetic_variation_deg == -1.2
    void = parse_sentence(frame("GPRMC,131745.00,V,,,,,,,120511,,,N"))
    assert isinstance(void, Rmc) and not void.valid and void.fix is Fix.NONE
    old = parse_sentence(frame("GPRMC,131745.00,A,4717.960847,N,00130.499476,W,0.0,,120511,,"))
    assert isinstance(old, Rmc) and old.mode is None and old.fix is Fix.AUTONOMOUS


def test_hdt_from_os5000() -> None:
    s = parse_sentence(b"$HCHDT,212.4,T*2C\r\n")
    assert s == Hdt("HC", 212.4)


def test_ohpr_default_layout_and_masks() -> None:
    line = frame("OHPR 353.8,-42.43,98.58,-11514.75,")
    assert parse_sentence(line) == Ohpr(heading_deg=353.8, mx=-42.43, my=98.58, mz=-11514.75)
    s = parse_sentence(OHPR_ROBUROC, OhprLayout(321))
    assert s == Ohpr(353.8, mx=-42.43, my=98.58, mz=-11514.75, ax_g=0.027, ay_g=-0.005, az_g=-1.034)
    m = parse_sentence(
        OHPR_MANUAL, OhprLayout.from_names("heading,pitch,roll,temp,mx,my,mz,ax,ay,az")
    )
    assert isinstance(m, Ohpr) and m.roll_deg == -14.0 and m.temperature_c == 28.4
    assert m.mx == 107971.90 and m.az_g == 0.978


def test_ohpr_checksum_rule_leaves_out_the_trailing_comma() -> None:
    body = OHPR_ROBUROC[1:-3]
    assert ohpr_checksum(body) == 0x3F
    assert xor_checksum(body) == 0x3F ^ 0x2C  # what a generic NMEA parser computes
    wrong = OHPR_ROBUROC[:-2] + b"13"
    with pytest.raises(NmeaError, match="checksum"):
        parse_sentence(wrong, OhprLayout(321))


def test_ohpr_field_count_and_layout_errors() -> None:
    with pytest.raises(NmeaError, match="7 values"):
        parse_sentence(OHPR_ROBUROC)  # default layout expects 4
    with pytest.raises(NmeaError, match="comma before"):
        parse_sentence(frame("OHPR 353.8,-42.43,98.58,-11514.75"))
    with pytest.raises(ValueError, match="one mask bit"):
        OhprLayout.from_names("heading,mx")
    with pytest.raises(ValueError, match="unknown OHPR field"):
        OhprLayout.from_names("heading,bogus")
    with pytest.raises(ValueError, match="mask 512"):
        OhprLayout(512)
    assert OhprLayout.from_names("mz,my,mx,heading").mask == 65
    assert OhprLayout.from_names("heading,mx,my,mz,ax,ay,az").mask == 321


def test_replies() -> None:
    assert parse_sentence(b"$PASHR,ACK*3D") == PashrReply("ACK", ())
    assert parse_sentence(b"$PASHR,NAK*30") == PashrReply("NAK", ())
    assert parse_sentence(b"$PASHR,SKP*3C") == PashrReply("SKP", ())
    assert parse_sentence(b"$PASHR,PRT,A,9*5A") == PashrReply("PRT", ("A", "9"))


@pytest.mark.parametrize(
    ("line", "match"),
    [
        (POS_MANUAL[:-3], "no checksum"),  # truncated before '*'
        (POS_MANUAL[:60], "no checksum"),
        (POS_MANUAL[:-2] + b"48", "checksum 48 but the line sums to 49"),
        (POS_MANUAL[:-1], "two hex digits"),
        (b"PASHR,ACK*3D", "start with"),
        (b"$PASHR,A\xffK*3D", "printable"),
        (frame("PASHR,POS,3,10,151858.00,4717.960848,N"), "17"),
        (
            frame(
                "PASHR,POS,3,10,151858.00,4717.960848,X,00130.499487,W,82.972,,0.0,0.0,-0.0,2.0,1.1,1.7,1.3,G010"
            ),
            "hemisphere",
        ),
        (
            frame(
                "PASHR,POS,3,10,151858.00,4767.960848,N,00130.499487,W,82.972,,0.0,0.0,-0.0,2.0,1.1,1.7,1.3,G010"
            ),
            "minutes",
        ),
        (
            frame(
                "PASHR,POS,3,10,151858.00,4717.960848,N,00130.499487,W,nan,,0.0,0.0,-0.0,2.0,1.1,1.7,1.3,G010"
            ),
            "altitude",
        ),
        (
            frame(
                "PASHR,POS,3,1x,151858.00,4717.960848,N,00130.499487,W,82.9,,0.0,0.0,-0.0,2.0,1.1,1.7,1.3,G010"
            ),
            "satellites",
        ),
        (
            frame(
                "PASHR,POS,3,10,251858.00,4717.960848,N,00130.499487,W,82.9,,0.0,0.0,-0.0,2.0,1.1,1.7,1.3,G010"
            ),
            "UTC",
        ),
        (
            frame(
                "PASHR,POS,3,10,151858.00,9117.960848,N,00130.499487,W,82.9,,0.0,0.0,-0.0,2.0,1.1,1.7,1.3,G010"
            ),
            "beyond 90",
        ),
        (
            frame(
                "GPGGA,131745.00,4717.960847,N,00130.499476,W,4,10,0.8,35.655,F,47.290,M,3.0,1000"
            ),
            "unit",
        ),
        (frame("GPRMC,131745.00,X,,,,,,,120511,,"), "status"),
        (frame("GPRMC,131745.00,A,,,,,,,321311,,"), "date"),
    ],
)
def test_bad_lines_name_the_problem(line: bytes, match: str) -> None:
    with pytest.raises(NmeaError, match=match):
        parse_sentence(line)


def test_unsupported_is_a_distinct_error() -> None:
    with pytest.raises(UnsupportedSentence):
        parse_sentence(b"$GPGSV,1,1,00*79")
    with pytest.raises(UnsupportedSentence):
        parse_sentence(b"$C320.5P0.2R-18.3T19.0*3C")  # OS5000 format 1, not parsed


def test_frame_writes_device_bytes() -> None:
    assert frame("PASHR,ACK") == b"$PASHR,ACK*3D\r\n"
    assert frame("PASHS,NME,POS,A,ON,0.05") == b"$PASHS,NME,POS,A,ON,0.05*24\r\n"
    assert frame("PASHS,POP,20") == b"$PASHS,POP,20*14\r\n"
    assert frame("OHPR 353.8,-42.43,98.58,-11514.75,0.027,-0.005,-1.034,") == OHPR_ROBUROC + b"\r\n"
