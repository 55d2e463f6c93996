"""RTCM framing and CRC-24Q (against pyrtcm), GPS_RTCM_DATA reassembly, correction age."""

from __future__ import annotations

import math

from hypothesis import given
from hypothesis import strategies as st
from pyrtcm import RTCMReader
from pyrtcm.rtcmhelpers import calc_crc24q

from altar.rtk.age import CorrectionMonitor
from altar.rtk.fragments import RtcmReassembler, fragment
from altar.rtk.rtcm import RtcmFramer, crc24q, encode_1005, frame, is_msm, message_type

# A station near Aalborg (ECEF metres).
ECEF = (3_454_000.1234, 601_000.5678, 5_322_000.9)
MSG_1005 = encode_1005(42, ECEF)


def _payload(number: int, body: bytes) -> bytes:
    return bytes((number >> 4, ((number & 0x0F) << 4) | (body[0] & 0x0F if body else 0))) + body


@given(st.binary(max_size=300))
def test_crc24q_matches_pyrtcm(data):
    assert crc24q(data) == calc_crc24q(data)


def test_a_1005_frame_is_parsed_by_pyrtcm():
    raw = frame(MSG_1005)
    assert crc24q(raw) == 0 and message_type(MSG_1005) == 1005
    msg = RTCMReader.parse(raw)
    assert msg.identity == "1005" and msg.DF003 == 42
    assert abs(msg.DF025 - ECEF[0]) < 1e-3 and abs(msg.DF027 - ECEF[2]) < 1e-3
    (got,) = RtcmFramer().feed(raw)
    assert got.raw == raw and got.gives_fix


@given(
    st.lists(
        st.tuples(st.sampled_from([1005, 1077, 1087, 1127, 1230, 4072]), st.binary(max_size=200)),
        max_size=8,
    ),
    st.lists(st.binary(max_size=40), min_size=9, max_size=9),
    st.lists(st.integers(1, 64), max_size=10),
)
def test_the_framer_returns_exactly_the_frames_from_garbage_and_any_chunking(
    messages, garbage, cuts
):
    frames = [frame(_payload(n, b)) for n, b in messages]
    # garbage without a preamble between the frames; then chunk the stream arbitrarily
    junk = [g.replace(b"\xd3", b"\x00") for g in garbage]
    stream = junk[0] + b"".join(f + j for f, j in zip(frames, junk[1:], strict=False))
    framer = RtcmFramer()
    got = []
    i = 0
    for c in [*cuts, len(stream)]:
        got += framer.feed(stream[i : i + c])
        i += c
    got += framer.feed(stream[i:])
    assert [g.raw for g in got] == frames


@given(st.binary(min_size=7, max_size=100), st.integers(3, 90))
def test_a_corrupted_frame_is_refused_and_the_next_one_still_comes(body, flip):
    good = frame(_payload(1077, body))
    bad = bytearray(frame(_payload(1077, body)))
    bad[min(flip, len(bad) - 1)] ^= 0x10
    framer = RtcmFramer()
    out = framer.feed(bytes(bad) + good)
    # A 0xD3 inside the damaged frame can look like a preamble whose length reaches past the
    # data: the framer then waits for that many bytes (at most 1029) before it can reject it.
    out += framer.feed(bytes(1029))
    assert [f.raw for f in out] == [good]
    assert framer.crc_failures >= 1


def test_msm_numbers():
    assert all(is_msm(n) for n in (1074, 1077, 1084, 1097, 1117, 1127, 1137))
    assert not any(is_msm(n) for n in (1005, 1070, 1078, 1230, 4072))


@given(st.binary(max_size=720), st.integers(0, 31))
def test_fragments_reassemble_to_the_message(message, seq):
    r = RtcmReassembler()
    out = [r.feed(f, d) for f, d in fragment(message, seq)]
    assert out[-1] == message and all(o is None for o in out[:-1])


def test_a_lost_fragment_drops_the_message_and_the_next_one_comes_whole():
    r = RtcmReassembler()
    first = fragment(bytes(range(200)) * 2, 1)  # 400 bytes: 3 fragments
    second = fragment(b"\x07" * 300, 2)
    assert r.feed(*first[0]) is None
    assert r.feed(*first[2]) is None  # fragment 1 lost: dropped
    assert [r.feed(f, d) for f, d in second][-1] == b"\x07" * 300
    assert r.dropped == 2  # the partial message, then its orphan fragment 2


def test_correction_age_and_loss_raised_once():
    m = CorrectionMonitor(5.0)
    assert math.isnan(m.age_s(1.0)) and not m.check(100.0)  # never had any: not "lost"
    m.on_frame(10.0)
    assert m.age_s(12.5) == 2.5 and m.flowing(15.0) and not m.check(15.0)
    assert m.check(15.1) and not m.check(20.0)
    m.on_frame(21.0)
    assert m.flowing(21.0) and m.check(30.0)
