"""Byte vectors built by hand from the device note (roburoc4-pure-udp.md), field by field."""

from __future__ import annotations

import math
import struct

import pytest

from altar.pure import (
    Ack,
    BatteryPropertiesReply,
    BatteryState,
    BatteryStatus,
    CommandLimits,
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
    IoType,
    LocalizationFlag,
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
    command_from_true,
    decode_client,
    decode_server,
    ticks_to_s,
)


def h(text: str) -> bytes:
    return bytes.fromhex(text)


# --- requests (client → server) ---------------------------------------------------------------
def test_get_differential_properties_is_the_manual_example() -> None:
    wire = h("01 00 06 00")  # §5: hdr 01, GET 00, service 6 as u16 LE
    assert GetProperties(6).encode() == wire
    assert decode_client(wire) == GetProperties(6)


def test_subscribe_differential_every_50_ms_is_example_a() -> None:
    wire = h("01 04 01 00 06 00 05")  # §13(a)
    assert Subscribe(6, 5).encode() == wire
    assert decode_client(wire) == Subscribe(6, 5)
    assert Subscribe(6, 10).encode()[-1] == 0x0A  # "for N = 100 ms the last byte is 0A"
    # [D] sends the same bytes with 02 as the first byte; a server must accept and echo it.
    assert decode_client(h("02 04 01 00 06 00 05")) == Subscribe(6, 5, header=2)


def test_query_directory_and_iocard() -> None:
    assert QueryDirectory(3).encode() == h("01 01 00 00 03 00")  # §6, 6 bytes
    # §6: hdr, 01, 02 00, Type u8 (2 = DI), Index i32 (8 = button A by the §12 reading): 9 bytes
    wire = h("01 01 02 00 02 08 00 00 00")
    assert QueryIoCard(IoType.DI, 8).encode() == wire
    assert decode_client(wire) == QueryIoCard(2, 8)


def test_replace_localization_layout() -> None:
    # §10: hdr 01, REPLACE 02, target 05 00, ts u64 (1337 = 0x539), X, Y, T f64: 36 bytes
    wire = (
        h("01 02 05 00")
        + h("39 05 00 00 00 00 00 00")
        + h("00 00 00 00 00 00 F0 3F")  # 1.0
        + h("00 00 00 00 00 00 00 C0")  # -2.0
        + h("18 2D 44 54 FB 21 09 40")  # pi
    )
    msg = ReplaceLocalization(1.0, -2.0, math.pi)
    assert msg.encode() == wire
    assert len(wire) == 36
    assert decode_client(wire) == msg


def test_differential_command_is_example_b() -> None:
    wire = h("FF 06 00 00 00 00 3F CD CC 4C 3E")  # §13(b): v 0.5, ω 0.2
    assert DifferentialCommand(0.5, 0.2).encode() == wire
    got = decode_client(wire)
    assert isinstance(got, DifferentialCommand)
    assert got.linear_mps == 0.5
    assert got.angular_radps == pytest.approx(0.2, abs=1e-7)


def test_true_units_command_divides_by_the_wheel_factor_like_kdhansen() -> None:
    # §13(b): [D] with its 1.3 factor sends 0.384615 and 0.153846 for true 0.5 and 0.2.
    cmd = command_from_true(0.5, 0.2, 1.3, CommandLimits())
    assert cmd.encode() == h("FF 06 00 4F EC C4 3E D9 89 1D 3E")
    # And the true speeds 0.65, 0.26 give the manual's own bytes.
    assert command_from_true(0.65, 0.26, 1.3, CommandLimits()).encode() == h(
        "FF 06 00 00 00 00 3F CD CC 4C 3E"
    )


def test_command_clamps_to_reported_limits_per_axis() -> None:
    lim = CommandLimits(-1.0, 2.0, -5.0, 5.0)
    cmd = command_from_true(13.0, -13.0, 1.3, lim)
    assert (cmd.linear_mps, cmd.angular_radps) == (2.0, -5.0)
    cmd = command_from_true(-13.0, 1.3, 1.3, lim)
    assert cmd.linear_mps == -1.0
    assert cmd.angular_radps == pytest.approx(1.0)


def test_iocard_command_robuRoc4_is_four_bytes() -> None:
    # §9: no AO, 8 DO → FF 02 00 <DO>, bit i = DO i
    msg = IoCardCommand((), (False, True, False, False, False, False, False, True))
    assert msg.encode() == h("FF 02 00 82")
    assert decode_client(h("FF 02 00 82")) == msg


# --- replies (server → client) ----------------------------------------------------------------
def test_directory_reply() -> None:
    wire = h("01 00 00 00 00") + h("01 00 00 00") + h("05 40 06 00")  # 5 + 4n
    msg = DirectoryReply((DirectoryEntry(0x0001, 0), DirectoryEntry(0x4005, 6)))
    assert msg.encode() == wire
    assert decode_server(wire) == msg


def test_notification_reply() -> None:
    wire = h("01 00 01 00 00") + h("06 00 05") + h("04 00 C8")  # {ID u16, Period u8}
    msg = NotificationReply((Subscription(6, 5), Subscription(4, 200)))
    assert msg.encode() == wire
    assert decode_server(wire) == msg


def test_iocard_properties_reply_is_21_bytes() -> None:
    wire = h("01 00 02 00 00 09 00 00 00 00 00 00 00 16 00 00 00 08 00 00 00")
    msg = IoCardPropertiesReply(9, 0, 22, 8)
    assert msg.encode() == wire
    assert decode_server(wire) == msg


def test_telemeter_properties_reply() -> None:
    # n i32 = 1, then X, Y, T, FoV, MinD, MaxD, D as f32: 9 + 28
    floats = (0.5, -0.25, 3.0, 0.5, 0.25, 2.0, 1.5)
    wire = h("01 00 03 00 00 01 00 00 00") + struct.pack("<7f", *floats)
    assert len(wire) == 37
    assert wire[9:13] == h("00 00 00 3F")
    msg = TelemeterPropertiesReply((TelemeterGeometry(*floats),))
    assert msg.encode() == wire
    assert decode_server(wire) == msg


def test_battery_properties_reply_is_14_bytes() -> None:
    wire = h("01 00 04 00 00 00 00 40 42 00 00 20 42 14")  # 48.0 V, 40.0 A·h, 20 %
    msg = BatteryPropertiesReply(48.0, 40.0, 20)
    assert msg.encode() == wire
    assert decode_server(wire) == msg


def test_localization_properties_reply_is_33_bytes() -> None:
    wire = (
        h("01 00 05 00 00")
        + h("00 00 00 00 00 00 F8 3F")  # 1.5
        + h("00 00 00 00 00 00 02 C0")  # -2.25
        + h("18 2D 44 54 FB 21 E9 3F")  # pi/4
        + h("10 00 00 00")
    )
    msg = LocalizationPropertiesReply(1.5, -2.25, math.pi / 4, 0x10)
    assert msg.encode() == wire
    assert decode_server(wire) == msg


def test_differential_properties_order_is_tls_tas_cls_cas() -> None:
    # 13 f32 after the prefix; distinct values show which field sits where.
    values = (1.0, 2.0, 0.5, -1.0, 2.0, -2.0, 5.0, -5.0, 1.625, -2.125, 1.5, -3.875, 0.6875)
    wire = h("01 00 06 00 00") + struct.pack("<13f", *values)
    assert len(wire) == 57
    assert wire[5:9] == h("00 00 80 3F")  # TLS 1.0
    assert wire[9:13] == h("00 00 00 40")  # TAS 2.0
    assert wire[13:17] == h("00 00 00 3F")  # CLS 0.5
    msg = decode_server(wire)
    assert isinstance(msg, DifferentialPropertiesReply)
    assert msg.target_linear_mps == 1.0
    assert msg.target_angular_radps == 2.0
    assert msg.current_linear_mps == 0.5
    assert msg.current_angular_radps == -1.0
    assert (msg.max_linear_mps, msg.min_linear_mps) == (2.0, -2.0)
    assert (msg.max_angular_radps, msg.min_angular_radps) == (5.0, -5.0)
    assert (msg.max_linear_accel_mps2, msg.min_linear_accel_mps2) == (1.625, -2.125)
    assert (msg.max_angular_accel_radps2, msg.min_angular_accel_radps2) == (1.5, -3.875)
    assert msg.width_m == 0.6875
    assert msg.encode() == wire
    assert CommandLimits.from_properties(msg) == CommandLimits(-2.0, 2.0, -5.0, 5.0)


def test_description_reply_and_acks() -> None:
    wire = h("01 01 00 00 00") + b"Differential"
    assert decode_server(wire) == DescriptionReply(0, "Differential")
    assert DescriptionReply(0, "Differential").encode() == wire
    # Subscription acknowledgement (inferred) and a refusal.
    assert decode_server(h("01 04 01 00 00")) == Ack(4, 1)
    refusal = decode_server(h("07 00 09 00 01"))
    assert refusal == Ack(0, 9, 1, header=7)
    assert isinstance(refusal, Ack)
    assert not refusal.ok
    # A GET reply that carries an error and no payload is an Ack, not a properties reply.
    assert decode_server(h("01 00 06 00 04")) == Ack(0, 6, 4)
    assert decode_server(h("00 01 02")) == ErrorTelegram(h("01 02"))


# --- statuses -------------------------------------------------------------------------------
def test_localization_status_is_example_c() -> None:
    wire = h(
        "FF 05 00 40 E2 01 00 00 00 00 00 00 00 00 00 00 00 F8 3F"
        "00 00 00 00 00 00 02 C0 18 2D 44 54 FB 21 E9 3F 10 00 00 00"
    )
    msg = decode_server(wire)
    assert msg == LocalizationStatus(123456, 1.5, -2.25, math.pi / 4, 0x10)
    assert isinstance(msg, LocalizationStatus)
    assert ticks_to_s(msg.timestamp_ticks) == pytest.approx(1234.56)
    assert msg.valid
    assert msg.flags == LocalizationFlag.PROPRIOCEPTIVE_INPUT
    assert msg.encode() == wire
    assert not LocalizationStatus(0, 0.0, 0.0, 0.0, LocalizationFlag.INVALID).valid


def test_differential_status_is_example_d() -> None:
    wire = h("FF 06 00 44 E2 01 00 00 00 00 00 00 00 00 3F 8F C2 F5 3E CD CC 4C 3E 5C 8F 42 3E")
    msg = decode_server(wire)
    assert isinstance(msg, DifferentialStatus)
    assert msg.timestamp_ticks == 123460
    assert msg.target_linear_mps == 0.5  # TLS
    assert msg.current_linear_mps == pytest.approx(0.48, abs=1e-7)  # CLS comes second
    assert msg.target_angular_radps == pytest.approx(0.2, abs=1e-7)  # TAS third
    assert msg.current_angular_radps == pytest.approx(0.19, abs=1e-7)
    assert msg.encode() == wire


def test_battery_and_telemeter_status() -> None:
    wire = h("FF 04 00 0A 00 00 00 00 00 00 00 02 5A")  # 13 bytes: Ok, 90 %
    assert decode_server(wire) == BatteryStatus(10, BatteryState.OK, 90)
    wire = h("FF 03 00 01 00 00 00 00 00 00 00 00 00 C0 3F 00 00 40 40")  # 19: 1.5 m, 3.0 m
    assert decode_server(wire) == TelemeterStatus(1, (1.5, 3.0))


def test_iocard_status_is_50_bytes_with_di_bit_order() -> None:
    ai = tuple(float(i) for i in range(9))
    di = [False] * 22
    di[0] = di[8] = di[21] = True  # front bumper, button A (§12 reading), RB
    wire = h("FF 02 00 05 00 00 00 00 00 00 00") + struct.pack("<9f", *ai) + h("01 01 20")
    assert len(wire) == 50
    msg = IoCardStatus(5, ai, tuple(di))
    assert msg.encode() == wire
    assert decode_server(wire) == msg
    with pytest.raises(PureDecodeError):
        decode_server(wire, StatusLayout(n_ai=8))


# --- what must be refused ---------------------------------------------------------------------
@pytest.mark.parametrize(
    "wire",
    [
        "",
        "FF",
        "FF 06 00 00",  # status shorter than its prefix
        "FF 06 00 00 00 00 00 00 00 00 00 00",  # Differential status, 12 bytes
        "FF 09 00 00 00 00 00 00 00 00 00",  # no status layout for service 9
        "FF 04 00 00 00 00 00 00 00 00 00 07 00",  # battery state 7 does not exist
        "FF 04 00 00 00 00 00 00 00 00 00 02 65",  # 101 %
        "FF 06 00 00 00 00 00 00 00 00 00 00 00 C0 7F 00 00 00 00 00 00 00 00 00 00 00 00",  # NaN
        "01 00 00 00 00 01 00 00",  # directory payload not a multiple of 4
        "01 00 01 00 00 06 00",  # notification payload not a multiple of 3
        "01 00 07 00 00 01",  # properties of an unknown service
        "01 00 04",  # response shorter than its prefix
        "01 00 03 00 00 02 00 00 00",  # telemeter: n = 2 but no entries
        "01 00 02 00 00 FF FF FF FF 00 00 00 00 00 00 00 00 00 00 00 00",  # negative count
    ],
)
def test_server_decoder_refuses(wire: str) -> None:
    with pytest.raises(PureDecodeError):
        decode_server(h(wire))


@pytest.mark.parametrize(
    "wire",
    [
        "",
        "00 00 06 00",  # 0x00 is the error-telegram header
        "01 00 06",
        "01 00 06 00 00",  # GET with a payload
        "01 04 01 00 06 00",  # subscribe without its period
        "01 01 00 00 03",  # directory query, 5 bytes
        "FF 06 00 00 00 00 3F",  # truncated command
        "FF 05 00 00",  # no command layout for Localization
        "FF 06 00 00 00 80 7F 00 00 00 00",  # +inf speed
    ],
)
def test_client_decoder_refuses(wire: str) -> None:
    with pytest.raises(PureDecodeError):
        decode_client(h(wire))


def test_unknown_request_keeps_its_prefix_for_an_error_reply() -> None:
    assert decode_client(h("09 05 01 00 06 00")) == OtherRequest(5, 1, h("06 00"), header=9)
    assert decode_client(h("01 01 04 00")) == OtherRequest(1, 4)  # QUERY on Battery


@pytest.mark.parametrize(
    "make",
    [
        lambda: GetProperties(6, header=0),
        lambda: GetProperties(6, header=0xFF),
        lambda: GetProperties(70000),
        lambda: Subscribe(6, 256),
        lambda: DifferentialCommand(math.nan, 0.0),
        lambda: DifferentialCommand(1e39, 0.0),
        lambda: BatteryStatus(0, 4, 50),
        lambda: LocalizationStatus(-1, 0.0, 0.0, 0.0, 0),
        lambda: DescriptionReply(0, "€"),
        lambda: Ack(0, 6, 0),  # a successful GET carries a payload: not an Ack
        lambda: CommandLimits(0.5, 2.0, -5.0, 5.0),  # range must contain 0
    ],
)
def test_construction_validates_and_names_the_value(make: object) -> None:
    with pytest.raises(ValueError) as info:
        make()  # type: ignore[operator]
    assert not isinstance(info.value, PureDecodeError)
    assert str(info.value)
