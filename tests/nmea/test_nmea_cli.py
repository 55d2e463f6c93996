"""`altar nmea decode`: JSON keys, exact decimal degrees, error records, exit codes."""

from __future__ import annotations

import io
import json
import sys
from pathlib import Path

import pytest

from altar.cli import main

DATA = Path(__file__).parents[1] / "data"


def _run(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, list[dict[str, object]]]:
    rc = main(["nmea", "decode", *args])
    out = capsys.readouterr().out
    return rc, [json.loads(line) for line in out.splitlines()]


def test_decode_mb100_lines(capsys: pytest.CaptureFixture[str]) -> None:
    rc, recs = _run(capsys, str(DATA / "mb100_manual_and_roburoc4.nmea"))
    assert rc == 0 and len(recs) == 8
    pos = recs[1]
    assert pos["type"] == "PASHR_POS" and "talker" not in pos
    assert abs(pos["lat"] - (57 + 0.9160300 / 60)) < 1e-9  # type: ignore[operator]
    assert abs(pos["lon"] - (9 + 59.1047863 / 60)) < 1e-9  # type: ignore[operator]
    assert pos["mode"] == 2 and pos["fix"] == "rtk_float" and pos["satellites"] == 10
    assert pos["speed_mps"] == pytest.approx(0.009 * 0.514444, rel=1e-5)
    assert pos["course_deg"] == 0.0 and pos["utc"] == "10:08:35.350" and pos["alt_m"] == 45.936
    gga = recs[2]
    assert gga["type"] == "GGA" and gga["talker"] == "GP" and gga["mode"] == 4
    assert gga["fix"] == "rtk_fixed" and gga["lat"] == pytest.approx(47.29934745, abs=1e-9)
    vtg = recs[3]
    assert vtg["type"] == "VTG" and vtg["mode"] == "A" and vtg["course_deg"] == 128.0
    assert recs[4] == {"type": "PASHR_ACK", "fields": []}


def test_decode_ohpr_with_fields(capsys: pytest.CaptureFixture[str]) -> None:
    rc, recs = _run(
        capsys,
        str(DATA / "os5000_roburoc4_mask321.nmea"),
        "--ohpr-fields",
        "heading,mx,my,mz,ax,ay,az",
    )
    assert rc == 0
    assert recs == [
        {
            "type": "OHPR",
            "heading_deg": 353.8,
            "mx": -42.43,
            "my": 98.58,
            "mz": -11514.75,
            "ax_g": 0.027,
            "ay_g": -0.005,
            "az_g": -1.034,
        }
    ]


def test_bad_lines_become_error_records_and_decoding_goes_on(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    stdin = (
        b"$PASHR,ACK*3E\r\nnot nmea \xff\xfe\r\n$GPVTG,128.00,T,129.92,M,0.17\n$HCHDT,212.4,T*2C"
    )
    monkeypatch.setattr(sys, "stdin", io.TextIOWrapper(io.BytesIO(stdin)))
    rc, recs = _run(capsys, "-")
    assert rc == 0 and len(recs) == 4
    assert recs[0]["error"].startswith("checksum 3E")  # type: ignore[union-attr]
    assert recs[0]["line"] == "$PASHR,ACK*3E"
    assert recs[1]["line"] == "not nmea \\xff\\xfe"
    assert "checksum" in recs[2]["error"]  # type: ignore[operator]
    assert recs[3] == {"type": "HDT", "talker": "HC", "heading_deg": 212.4}


def test_unreadable_file_exits_1(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    assert main(["nmea", "decode", str(tmp_path / "missing.nmea")]) == 1
    assert "cannot read" in capsys.readouterr().err


def test_bad_field_list_exits_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["nmea", "decode", "--ohpr-fields", "heading,mx", "-"]) == 2
    assert "one mask bit" in capsys.readouterr().err
