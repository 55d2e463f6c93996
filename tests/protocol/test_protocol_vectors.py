"""Byte-exact vectors for every packet, written by hand from docs/protocol.md (little-endian)."""

from __future__ import annotations

import math

import pytest

from altar.protocol import (
    Abort,
    AbortResponse,
    AddWaypoint,
    AddWaypointResponse,
    AimStatus,
    BatteryStatus,
    Cancel,
    CancelResponse,
    ClearWaypoints,
    ClearWaypointsResponse,
    DiagnosticsFlag,
    DiagnosticsStatus,
    DifferentialStatus,
    GetMode,
    GetModeResponse,
    GetWaypoints,
    GetWaypointsResponse,
    GpsStatus,
    GuidanceStatus,
    LocalisationStatus,
    MagnetometerStatus,
    PoseStatus,
    ProtocolError,
    RequestDecoder,
    RobotPacketDecoder,
    SetDifferential,
    SetDifferentialResponse,
    SetMode,
    SetModeResponse,
    Subscribe,
    SubscribeResponse,
    SystemErrorCode,
    SystemErrorPacket,
    encode,
    system_error_meaning,
)

# IEEE-754 little-endian constants, by hand.
F64_57 = "00 00 00 00 00 80 4c 40"
F64_10 = "00 00 00 00 00 00 24 40"
F64_90 = "00 00 00 00 00 80 56 40"
F64_180 = "00 00 00 00 00 80 66 40"
F64_270 = "00 00 00 00 00 e0 70 40"
F64_M1_5 = "00 00 00 00 00 00 f8 bf"
F64_2 = "00 00 00 00 00 00 00 40"

REQUESTS = [
    (Subscribe(0x01, 0x10, 10), "01 01 10 0a 00"),
    (Subscribe(0x2A, 0x13, 6667), "2a 01 13 0b 1a"),
    (Cancel(0x02, 0x11), "02 02 11"),
    (SetMode(0x03, 1), "03 03 01"),
    (GetMode(0x04), "04 04"),
    (Abort(0xFE), "fe 05"),
    (SetDifferential(0x06, 1.0, -0.5), "06 06 00 00 80 3f 00 00 00 bf"),
    (AddWaypoint(0x07, 57.0, 10.0), f"07 07 {F64_57} {F64_10}"),
    (ClearWaypoints(0x08), "08 08"),
    (GetWaypoints(0x09, 2, 5), "09 09 02 05"),
]

ROBOT_PACKETS = [
    (SubscribeResponse(0x01, 0x00), "01 01 00"),
    (CancelResponse(0x02, 0x02), "02 02 02"),
    (SetModeResponse(0x03, 0x05), "03 03 05"),
    (GetModeResponse(0x04, 2, 0x00), "04 04 02 00"),
    (AbortResponse(0xFE, 0x00), "fe 05 00"),
    (SetDifferentialResponse(0x06, 0x03), "06 06 03"),
    (AddWaypointResponse(0x07, 0x06), "07 07 06"),
    (ClearWaypointsResponse(0x08, 0x00), "08 08 00"),
    (
        GetWaypointsResponse(0x09, 1, 2, ((57.0, 10.0), (-1.5, 2.0)), 0x00),
        f"09 09 01 02 02 00 00 00 00 00 00 00 {F64_57} {F64_10} {F64_M1_5} {F64_2} 00",
    ),
    (GetWaypointsResponse(0x0A, 0, 0, (), 0x00), "0a 09 00 00 00 00 00 00 00 00 00 00 00"),
    (GpsStatus(57.0, 10.0), f"ff 10 {F64_57} {F64_10}"),
    (MagnetometerStatus(90.0), f"ff 11 {F64_90}"),
    (BatteryStatus(2, 87), "ff 04 02 57"),
    (
        LocalisationStatus(180.0, 57.0, 10.0, 0x01020304),
        f"ff 05 {F64_180} {F64_57} {F64_10} 04 03 02 01",
    ),
    (DifferentialStatus(0.5, -1.0), "ff 06 00 00 00 3f 00 00 80 bf"),
    (GuidanceStatus(1, 0x17, 3, -0.25, 12.5), "ff 12 01 17 03 00 00 00 80 be 00 00 48 41"),
    (
        PoseStatus(57.0, 10.0, 270.0, 1.5, 3, 12),
        f"ff 13 {F64_57} {F64_10} {F64_270} 00 00 c0 3f 03 0c",
    ),
    (AimStatus(57.0, 10.0), f"ff 14 {F64_57} {F64_10}"),
    (
        # latency 0.25, offset −3600.25, age 0.5, lever arm (−0.5, 0.25), scales 0.75 and
        # 1.03125, flags suspect|settled|learnt, suspect 1 (antenna)
        DiagnosticsStatus(0.25, -3600.25, 0.5, -0.5, 0.25, 0.75, 1.03125, 0x19, 1),
        "ff 15 00 00 80 3e 00 04 61 c5 00 00 00 3f 00 00 00 bf 00 00 80 3e"
        " 00 00 40 3f 00 00 84 3f 19 01",
    ),
    (SystemErrorPacket(0x07), "00 07"),
]

SIZES = {  # the contract's "total bytes" column
    SubscribeResponse: 3,
    GetModeResponse: 4,
    GpsStatus: 18,
    MagnetometerStatus: 10,
    BatteryStatus: 4,
    LocalisationStatus: 30,
    DifferentialStatus: 10,
    GuidanceStatus: 14,
    PoseStatus: 32,
    AimStatus: 18,
    DiagnosticsStatus: 32,
    SystemErrorPacket: 2,
}


@pytest.mark.parametrize(("packet", "hexbytes"), REQUESTS, ids=lambda v: type(v).__name__)
def test_request_vector(packet: object, hexbytes: str) -> None:
    data = bytes.fromhex(hexbytes)
    assert encode(packet) == data  # type: ignore[arg-type]
    dec = RequestDecoder()
    dec.feed(data)
    assert list(dec) == [packet]
    assert dec.pending == 0


@pytest.mark.parametrize(("packet", "hexbytes"), ROBOT_PACKETS, ids=lambda v: type(v).__name__)
def test_robot_packet_vector(packet: object, hexbytes: str) -> None:
    data = bytes.fromhex(hexbytes)
    assert encode(packet) == data  # type: ignore[arg-type]
    if type(packet) in SIZES:
        assert len(data) == SIZES[type(packet)]
    dec = RobotPacketDecoder()
    dec.feed(data)
    assert list(dec) == [packet]


def test_diagnostics_nan_fields_travel_as_nan() -> None:
    # Before the clock settles (and with no RTCM) the contract sends NaN: quiet NaN 0x7FC00000.
    p = DiagnosticsStatus(float("nan"), float("nan"), float("nan"), -0.5, 0.25, 1.0, 1.0, 0, 0)
    data = encode(p)
    assert data[:14] == bytes.fromhex("ff 15 00 00 c0 7f 00 00 c0 7f 00 00 c0 7f")
    assert data[-2:] == b"\x00\x00"
    dec = RobotPacketDecoder()
    dec.feed(data)
    (got,) = list(dec)
    assert isinstance(got, DiagnosticsStatus) and encode(got) == data
    assert math.isnan(got.clock_offset_s) and got.antenna_x_m == -0.5


def test_diagnostics_flag_bits_are_the_contract_s() -> None:
    assert [int(f) for f in DiagnosticsFlag] == [0x01, 0x02, 0x04, 0x08, 0x10]


def test_system_error_0x0a_is_configuration_suspect() -> None:
    assert SystemErrorCode.CONFIG_SUSPECT == 0x0A
    assert "suspect" in system_error_meaning(0x0A)
    assert encode(SystemErrorPacket(SystemErrorCode.CONFIG_SUSPECT)) == b"\x00\x0a"


def test_request_sizes_match_the_contract() -> None:
    sizes = [len(encode(p)) for p, _ in REQUESTS]  # type: ignore[arg-type]
    assert sizes == [5, 5, 3, 3, 2, 2, 10, 18, 2, 4]


def test_waypoints_response_size_is_13_plus_16n() -> None:
    for n in (0, 1, 7):
        p = GetWaypointsResponse(1, 1, n, tuple((1.0, 2.0) for _ in range(n)), 0)
        assert len(encode(p)) == 13 + 16 * n


def test_f32_fields_are_rounded_on_construction() -> None:
    p = SetDifferential(1, 0.1, 0.2)
    assert p.linear_mps != 0.1 and abs(p.linear_mps - 0.1) < 1e-8
    dec = RequestDecoder()
    dec.feed(encode(p))
    assert dec.next_packet() == p


@pytest.mark.parametrize(
    ("make", "fragment"),
    [
        (lambda: Subscribe(0, 0x10, 1), "header"),
        (lambda: GetMode(0xFF), "header"),
        (lambda: Subscribe(1, 256, 1), "sensor_id"),
        (lambda: Subscribe(1, 0x10, 65536), "period_ticks"),
        (lambda: SetMode(1, -1), "mode"),
        (lambda: SetDifferential(1, 1e39, 0.0), "binary32"),
        (lambda: AddWaypoint(1, "57", 10.0), "lat_deg"),
        (lambda: BatteryStatus(True, 3), "state"),
        (lambda: SystemErrorPacket(300), "code"),
        (lambda: DiagnosticsStatus(0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 256, 0), "flags"),
        (lambda: DiagnosticsStatus(0.0, 0.0, 0.0, 0.0, 0.0, 1e39, 1.0, 0, 0), "binary32"),
        (lambda: GetWaypointsResponse(1, 0, 0, ((1.0,),), 0), "pair"),
    ],
)
def test_construction_names_the_bad_value(make: object, fragment: str) -> None:
    with pytest.raises(ValueError, match=fragment):
        make()  # type: ignore[operator]


@pytest.mark.parametrize(
    ("hexbytes", "offset", "byte"),
    [
        ("00", 0, 0x00),  # system-error header from the MCC
        ("ff 10", 0, 0xFF),  # status header from the MCC
        ("04 04 05 0a", 3, 0x0A),  # Get mode, Abort, then an unknown type 0x0A
        ("01 00", 1, 0x00),  # type 0
    ],
)
def test_request_decoder_errors_name_byte_and_offset(hexbytes: str, offset: int, byte: int) -> None:
    dec = RequestDecoder()
    dec.feed(bytes.fromhex(hexbytes))
    with pytest.raises(ProtocolError) as info:
        list(dec)
    assert (info.value.offset, info.value.byte) == (offset, byte)
    assert f"0x{byte:02X}" in str(info.value) and f"offset {offset}" in str(info.value)
    with pytest.raises(ProtocolError):  # stays failed
        dec.next_packet()


def test_packets_before_the_bad_byte_come_out_first() -> None:
    dec = RequestDecoder()
    dec.feed(bytes.fromhex("04 04 05 05 00"))
    assert dec.next_packet() == GetMode(4)
    assert dec.next_packet() == Abort(5)
    with pytest.raises(ProtocolError) as info:
        dec.next_packet()
    assert info.value.offset == 4


@pytest.mark.parametrize(
    ("hexbytes", "offset", "byte"),
    [
        ("ff 02", 1, 0x02),  # IOcard has no status layout
        ("ff 99", 1, 0x99),
        ("05 0a 00", 1, 0x0A),
        ("09 09 01 00 00 00 01 00 00 00 00 00", 6, 0x01),  # N = 65536
        ("09 09 01 00 ff ff 00 00 00 00 00 80", 11, 0x80),  # N ≥ 2^63
    ],
)
def test_robot_decoder_errors(hexbytes: str, offset: int, byte: int) -> None:
    dec = RobotPacketDecoder()
    dec.feed(bytes.fromhex(hexbytes))
    with pytest.raises(ProtocolError) as info:
        list(dec)
    assert (info.value.offset, info.value.byte) == (offset, byte)


def test_n_of_65535_is_accepted_once_complete() -> None:
    dec = RobotPacketDecoder()
    dec.feed(bytes.fromhex("09 09 01 00 ff ff 00 00 00 00 00 00"))
    assert dec.next_packet() is None  # waits for 65535 points, no error


def test_offsets_count_the_whole_stream() -> None:
    dec = RobotPacketDecoder()
    for _ in range(5000):
        dec.feed(encode(GpsStatus(1.0, 2.0)))
        assert dec.next_packet() is not None
    dec.feed(b"\xff\x77")
    with pytest.raises(ProtocolError) as info:
        dec.next_packet()
    assert info.value.offset == 5000 * 18 + 1


def test_end_of_stream_inside_a_packet() -> None:
    dec = RobotPacketDecoder()
    dec.feed(bytes.fromhex("ff 10 00"))
    assert dec.next_packet() is None
    with pytest.raises(ProtocolError) as info:
        dec.end_of_stream()
    assert (info.value.offset, info.value.byte) == (0, 0xFF)
