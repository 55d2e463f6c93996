"""Hypothesis: any bytes either decode or raise PureDecodeError, whole or truncated; every
telegram round-trips through its bytes."""

from __future__ import annotations

from typing import Any

from hypothesis import given, settings
from hypothesis import strategies as st

from altar.pure import (
    Ack,
    BatteryPropertiesReply,
    BatteryStatus,
    DescriptionReply,
    DifferentialCommand,
    DifferentialPropertiesReply,
    DifferentialStatus,
    DirectoryEntry,
    DirectoryReply,
    ErrorTelegram,
    GetProperties,
    IoCardCommand,
    IoCardPropertiesReply,
    IoCardStatus,
    LocalizationPropertiesReply,
    LocalizationStatus,
    NotificationReply,
    OtherRequest,
    PureDecodeError,
    QueryDirectory,
    QueryIoCard,
    ReplaceLocalization,
    StatusLayout,
    Subscribe,
    Subscription,
    TelemeterGeometry,
    TelemeterPropertiesReply,
    TelemeterStatus,
    decode_client,
    decode_server,
)

LAYOUT = StatusLayout()
f32 = st.floats(width=32, allow_nan=False, allow_infinity=False)
f64 = st.floats(allow_nan=False, allow_infinity=False)
u8, u16 = st.integers(0, 0xFF), st.integers(0, 0xFFFF)
u64 = st.integers(0, (1 << 64) - 1)
hdr = st.integers(1, 0xFE)
layouts = st.builds(
    StatusLayout,
    st.integers(0, 12),
    st.integers(0, 4),
    st.integers(0, 30),
    st.integers(0, 12),
    st.integers(0, 4),
)

server_telegrams = st.one_of(
    st.builds(
        DirectoryReply, st.lists(st.builds(DirectoryEntry, u16, u16), max_size=8).map(tuple), hdr
    ),
    st.builds(
        NotificationReply, st.lists(st.builds(Subscription, u16, u8), max_size=6).map(tuple), hdr
    ),
    st.builds(IoCardPropertiesReply, *[st.integers(0, (1 << 31) - 1)] * 4, hdr),
    st.builds(
        TelemeterPropertiesReply,
        st.lists(st.builds(TelemeterGeometry, *[f32] * 7), max_size=3).map(tuple),
        hdr,
    ),
    st.builds(BatteryPropertiesReply, f32, f32, u8, hdr),
    st.builds(LocalizationPropertiesReply, f64, f64, f64, st.integers(0, (1 << 32) - 1), hdr),
    st.builds(DifferentialPropertiesReply, *[f32] * 13, hdr),
    st.builds(DescriptionReply, u16, st.text(st.characters(max_codepoint=255), max_size=30), hdr),
    st.builds(Ack, st.sampled_from([2, 3, 4, 5, 6]), u16, u8, st.binary(max_size=4), hdr),
    st.builds(ErrorTelegram, st.binary(max_size=8)),
    st.builds(BatteryStatus, u64, st.integers(0, 3), st.integers(0, 100)),
    st.builds(LocalizationStatus, u64, f64, f64, f64, st.integers(0, (1 << 32) - 1)),
    st.builds(DifferentialStatus, u64, f32, f32, f32, f32),
    st.builds(TelemeterStatus, u64, st.lists(f32, min_size=2, max_size=2).map(tuple)),
    st.builds(
        IoCardStatus,
        u64,
        st.lists(f32, min_size=9, max_size=9).map(tuple),
        st.lists(st.booleans(), min_size=22, max_size=22).map(tuple),
    ),
)

client_telegrams = st.one_of(
    st.builds(GetProperties, u16, hdr),
    st.builds(QueryDirectory, u16, hdr),
    st.builds(QueryIoCard, u8, st.integers(-(1 << 31), (1 << 31) - 1), hdr),
    st.builds(Subscribe, u16, u8, hdr),
    st.builds(ReplaceLocalization, f64, f64, f64, u64, hdr),
    st.builds(DifferentialCommand, f32, f32),
    st.builds(
        IoCardCommand, st.just(()), st.lists(st.booleans(), min_size=8, max_size=8).map(tuple)
    ),
    st.builds(OtherRequest, st.integers(7, 255), u16, st.binary(max_size=6), hdr),
)


def _total(decode: Any, data: bytes, layout: StatusLayout = LAYOUT) -> object | None:
    """Decode, or None on the declared error; any other exception fails the test."""
    try:
        return decode(data, layout)
    except PureDecodeError:
        return None


@settings(max_examples=400)
@given(st.binary(max_size=80), layouts)
def test_any_bytes_decode_or_raise_the_declared_error(data: bytes, layout: StatusLayout) -> None:
    for decode in (decode_server, decode_client):
        msg = _total(decode, data, layout)
        if msg is None:
            continue
        again = _total(decode, msg.encode(), layout)  # type: ignore[attr-defined]
        assert again == msg
        if not isinstance(msg, IoCardStatus | IoCardCommand):  # DI/DO padding bits are dropped
            assert msg.encode() == data  # type: ignore[attr-defined]


@settings(max_examples=300)
@given(st.sampled_from([0x00, 0x01, 0x02, 0x7F, 0xFE, 0xFF]), st.binary(max_size=60))
def test_prefixed_noise_decodes_or_raises(first: int, rest: bytes) -> None:
    # Plain random bytes seldom start with a real header; these always do.
    data = bytes([first]) + rest
    for decode in (decode_server, decode_client):
        _total(decode, data)


@settings(max_examples=300)
@given(server_telegrams)
def test_server_telegrams_round_trip_and_truncate_cleanly(msg: Any) -> None:
    wire = msg.encode()
    assert decode_server(wire) == msg
    for i in range(len(wire)):  # byte by byte: every truncation decodes or raises
        _total(decode_server, wire[:i])


@settings(max_examples=300)
@given(client_telegrams)
def test_client_telegrams_round_trip_and_truncate_cleanly(msg: Any) -> None:
    wire = msg.encode()
    assert decode_client(wire) == msg
    for i in range(len(wire)):
        _total(decode_client, wire[:i])


@settings(max_examples=300)
@given(st.one_of(server_telegrams, client_telegrams), st.data())
def test_one_corrupted_byte_decodes_or_raises(msg: Any, data: st.DataObject) -> None:
    wire = bytearray(msg.encode())
    if not wire:
        return
    i = data.draw(st.integers(0, len(wire) - 1))
    wire[i] = data.draw(u8)
    for decode in (decode_server, decode_client):
        _total(decode, bytes(wire))
