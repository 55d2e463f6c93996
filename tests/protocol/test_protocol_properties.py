"""Hypothesis: every packet type round-trips; any bytes decode or raise ProtocolError, whatever
the chunking, with the same packets and the same error."""

from __future__ import annotations

import itertools
from typing import Any

from hypothesis import given, settings
from hypothesis import strategies as st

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
    SystemErrorPacket,
    encode,
)

u8 = st.integers(0, 255)
u16 = st.integers(0, 0xFFFF)
u32 = st.integers(0, 0xFFFFFFFF)
hdr = st.integers(1, 254)
f64 = st.floats(allow_nan=True, allow_infinity=True)
f32 = st.floats(width=32, allow_nan=True, allow_infinity=True)
point = st.tuples(f64, f64)

requests = st.one_of(
    st.builds(Subscribe, hdr, u8, u16),
    st.builds(Cancel, hdr, u8),
    st.builds(SetMode, hdr, u8),
    st.builds(GetMode, hdr),
    st.builds(Abort, hdr),
    st.builds(SetDifferential, hdr, f32, f32),
    st.builds(AddWaypoint, hdr, f64, f64),
    st.builds(ClearWaypoints, hdr),
    st.builds(GetWaypoints, hdr, u8, u8),
)
robot_packets = st.one_of(
    *(
        st.builds(cls, hdr, u8)
        for cls in (
            SubscribeResponse,
            CancelResponse,
            SetModeResponse,
            AbortResponse,
            SetDifferentialResponse,
            AddWaypointResponse,
            ClearWaypointsResponse,
        )
    ),
    st.builds(GetModeResponse, hdr, u8, u8),
    st.builds(GetWaypointsResponse, hdr, u8, u8, st.lists(point, max_size=6).map(tuple), u8),
    st.builds(GpsStatus, f64, f64),
    st.builds(MagnetometerStatus, f64),
    st.builds(BatteryStatus, u8, u8),
    st.builds(LocalisationStatus, f64, f64, f64, u32),
    st.builds(DifferentialStatus, f32, f32),
    st.builds(GuidanceStatus, u8, u8, u16, f32, f32),
    st.builds(PoseStatus, f64, f64, f64, f32, u8, u8),
    st.builds(AimStatus, f64, f64),
    st.builds(DiagnosticsStatus, f32, f32, f32, f32, f32, f32, f32, u8, u8),
    st.builds(SystemErrorPacket, u8),
)


def _decode(decoder: Any, chunks: list[bytes]) -> tuple[list[bytes], ProtocolError | None]:
    """Feed chunks; the packets (re-encoded, so NaN compares) and the error, if any."""
    out: list[bytes] = []
    try:
        for chunk in chunks:
            decoder.feed(chunk)
            while (p := decoder.next_packet()) is not None:
                out.append(encode(p))
    except ProtocolError as e:
        return out, e
    return out, None


def _chunked(data: bytes, cuts: list[int]) -> list[bytes]:
    edges = sorted({0, len(data), *(c % (len(data) + 1) for c in cuts)})
    return [data[a:b] for a, b in itertools.pairwise(edges)]


@settings(max_examples=300, deadline=None)
@given(st.lists(requests, min_size=1, max_size=8))
def test_requests_round_trip(packets: list[Any]) -> None:
    data = b"".join(encode(p) for p in packets)
    got, err = _decode(RequestDecoder(), [data])
    assert err is None
    assert got == [encode(p) for p in packets]
    got1, _ = _decode(RequestDecoder(), [data[i : i + 1] for i in range(len(data))])
    assert got1 == got


@settings(max_examples=300, deadline=None)
@given(st.lists(robot_packets, min_size=1, max_size=8))
def test_robot_packets_round_trip(packets: list[Any]) -> None:
    data = b"".join(encode(p) for p in packets)
    dec = RobotPacketDecoder()
    dec.feed(data)
    decoded = list(dec)
    assert [encode(p) for p in decoded] == [encode(p) for p in packets]
    for a, b in zip(decoded, packets, strict=True):  # equal field by field unless NaN is involved
        assert a == b or "nan" in repr(a)
    got1, err = _decode(RobotPacketDecoder(), [data[i : i + 1] for i in range(len(data))])
    assert err is None and got1 == [encode(p) for p in packets]


def _fuzz(make: Any, data: bytes, cuts: list[int]) -> None:
    whole = _decode(make(), [data])
    one_by_one = _decode(make(), [data[i : i + 1] for i in range(len(data))])
    chunked = _decode(make(), _chunked(data, cuts))
    assert whole == one_by_one == chunked
    err = whole[1]
    if err is not None:
        assert 0 <= err.offset < len(data) and data[err.offset] == err.byte


# Raw bytes, and valid packets with garbage spliced in (to get past the first header byte).
def _streams(packets: st.SearchStrategy[Any]) -> st.SearchStrategy[bytes]:
    spliced = st.lists(
        st.one_of(packets.map(encode), st.binary(min_size=1, max_size=4)), max_size=8
    ).map(b"".join)
    return st.one_of(st.binary(max_size=64), spliced)


@settings(max_examples=400, deadline=None)
@given(_streams(requests), st.lists(st.integers(0, 200), max_size=6))
def test_fuzz_request_decoder(data: bytes, cuts: list[int]) -> None:
    _fuzz(RequestDecoder, data, cuts)


@settings(max_examples=400, deadline=None)
@given(_streams(robot_packets), st.lists(st.integers(0, 200), max_size=6))
def test_fuzz_robot_decoder(data: bytes, cuts: list[int]) -> None:
    _fuzz(RobotPacketDecoder, data, cuts)
