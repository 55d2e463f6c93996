"""MB100 emulator, sans-IO: the bytes it writes and how it answers commands."""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from altar.nmea import Fix, Gga, PashrPos, PashrReply, frame, parse_sentence
from altar.sim.gps_emulator import ACK, NAK, Mb100Device, Mb100Params, format_pos


@dataclass(frozen=True)
class FakeFix:
    t_fix_s: float
    lat_deg: float = 57.01526716666667
    lon_deg: float = 9.985079771666667
    alt_m: float = 45.936
    speed_mps: float = 0.009 * 1852 / 3600
    course_deg: float = 0.0
    position_mode: int = 2
    satellites: int = 10


def test_pos_bytes_match_the_real_capture() -> None:
    p = Mb100Params(utc_at_t0_s=10 * 3600 + 8 * 60 + 35.35, correction_age_s=0.4)
    line = format_pos(FakeFix(0.0), p, vertical_speed_mps=-0.0003)
    assert line == (
        b"$PASHR,POS,2,10,100835.35,5700.9160300,N,00959.1047863,E,045.936,0.4,000.0,000.009,"
        b"-000.003,1.7,0.9,1.4,0.9,Hp23*04\r\n"
    )


def test_pos_round_trips_to_1e_9_degrees_everywhere() -> None:
    for lat, lon in [(57.0, 9.98), (-33.9, -70.6), (0.0, 179.9999999), (89.99999999, -0.0000001)]:
        s = parse_sentence(format_pos(FakeFix(1.0, lat, lon, position_mode=3), Mb100Params()))
        assert isinstance(s, PashrPos) and s.fix is Fix.RTK_FIXED
        assert abs(s.lat_deg - lat) < 1e-9 and abs(s.lon_deg - lon) < 1e-9  # type: ignore[operator]


def test_outputs_follow_the_configured_interval() -> None:
    dev = Mb100Device(Mb100Params(pos_interval_s=0.1))
    out = dev.fixes([FakeFix(k * 0.05) for k in range(20)])
    assert out.count(b"$PASHR,POS") == 10


def test_commands_ack_nak_pop_reset_and_prt() -> None:
    dev = Mb100Device(Mb100Params(max_rate_hz=10, baud_code=6))
    assert dev.receive(b"$PASHQ,PRT,A*4C\r\n") == frame("PASHR,PRT,A,6")
    assert dev.receive(b"$PASHS,SPD,A,9*4A\r\n") == ACK and dev.baud_code == 9
    assert dev.receive(b"$PASHS,POP,20*14\r\n") == NAK  # no [W] option
    assert dev.receive(frame("PASHS,POP,10")) == ACK
    assert dev.outputs["POS"].interval_s is None  # POP reset every output
    assert dev.receive(frame("PASHS,NME,POS,A,ON,0.05")) == NAK  # faster than POP
    assert dev.receive(b"$PASHS,NME,POS,A,ON,0.1\r\n") == ACK  # *cc optional on input
    assert dev.receive(b"$PASHS,NME,POS,A,ON,0.1*00\r\n") == NAK  # a wrong one is not
    assert dev.receive(frame("PASHS,NME,GGA,A,ON,0.1")) == ACK
    out = dev.fixes([FakeFix(0.0)])
    pos, gga = (parse_sentence(line) for line in out.split(b"\r\n")[:2])
    assert isinstance(pos, PashrPos) and isinstance(gga, Gga) and gga.fix is Fix.RTK_FLOAT
    assert parse_sentence(dev.receive(b"$PASHQ,POS*3B\r\n")) == pos
    assert dev.receive(frame("PASHS,NME,ALL,A,OFF")) == ACK and dev.fixes([FakeFix(1)]) == b""
    assert dev.receive(b"$PASHS,BOGUS\r\n") == NAK
    assert isinstance(parse_sentence(ACK), PashrReply)


def test_bad_params() -> None:
    with pytest.raises(ValueError, match="port"):
        Mb100Params(port="D")


def test_utc_is_the_true_time_plus_the_epoch_the_emulator_is_given() -> None:
    # The simulated robot moves the epoch to put its clock off GPS time (and to step it); the
    # sentences (POS and GGA) keep writing the fix's true time on top of it, wrapping at midnight.
    dev = Mb100Device(Mb100Params(gga_interval_s=0.05))
    assert dev.utc_at_t0_s == 10 * 3600.0
    dev.utc_at_t0_s = 86400.0 - 3600.3
    out = dev.fixes([FakeFix(0.0), FakeFix(3600.5)])
    times = [
        s.utc_s
        for s in (parse_sentence(line) for line in out.split(b"\r\n") if line)
        if isinstance(s, PashrPos | Gga)
    ]
    assert times == pytest.approx([82799.7, 82799.7, 0.2, 0.2])
