"""Framer and decoder: endings, garbage, NULs, over-long lines, and chunking invariance."""

from __future__ import annotations

from pathlib import Path

from hypothesis import given, settings
from hypothesis import strategies as st

from altar.nmea import (
    BadSentence,
    Frame,
    FrameError,
    Framer,
    NmeaDecoder,
    NmeaError,
    OhprLayout,
    PashrPos,
    TextLine,
    parse_sentence,
)
from altar.nmea.sentences import Gga, Hdt, Ohpr, PashrReply, Rmc, Vtg

DATA = Path(__file__).parents[1] / "data"
CAPTURES = [
    line for f in sorted(DATA.glob("*.nmea")) for line in f.read_bytes().split(b"\r\n") if line
]
SENTENCE_TYPES = (PashrPos, Gga, Rmc, Vtg, Hdt, Ohpr, PashrReply)


def _pos_line() -> bytes:
    return next(c for c in CAPTURES if c.startswith(b"$PASHR,POS"))


def test_every_ending_style() -> None:
    pos = _pos_line()
    for end in (b"\r\n", b"\r", b"\n", b"\n\r"):
        events = Framer().feed((pos + end) * 3)
        assert events == [Frame(pos)] * 3


def test_partial_reads_and_roburoc_style_cr_split() -> None:
    pos = _pos_line()
    f = Framer()
    stream = (pos + b"\r\n") * 2
    out = []
    for i in range(0, len(stream), 7):
        out += f.feed(stream[i : i + 7])
    assert out == [Frame(pos), Frame(pos)]
    assert f.pending == 0


def test_leading_garbage_nul_bytes_and_text_lines() -> None:
    pos = _pos_line()
    f = Framer()
    events = f.feed(b"\x00\x00\xfe\x01junk" + pos[:20] + b"\x00" + pos[20:] + b"\r\nCMD:X\r\n")
    assert events == [Frame(pos), TextLine(b"CMD:X")]
    assert f.garbage_bytes == 3 + 2 + 4  # NULs, then the bytes before '$'


def test_truncated_line_followed_by_a_new_sentence() -> None:
    pos = _pos_line()
    events = Framer().feed(pos[:40] + pos + b"\r\n")
    assert events == [
        FrameError("truncated: a new '$' began before the line ended", pos[:40]),
        Frame(pos),
    ]


def test_overlong_line_is_bounded_and_recovers() -> None:
    pos = _pos_line()
    f = Framer(max_line=128)
    events = f.feed(b"$" + b"A" * 1000)
    assert f.pending <= 128
    assert len(events) == 1 and isinstance(events[0], FrameError)
    assert "longer than 128" in events[0].reason
    events = f.feed(b"B" * 500 + b"\r\n" + pos + b"\r\n")
    assert events == [Frame(pos)]


def test_decoder_counts() -> None:
    pos = _pos_line()
    d = NmeaDecoder()
    events = d.feed(
        pos + b"\r\n" + pos[:-1] + b"0\r\n" + pos[:50] + b"\r\n$GPGSV,1,1,00*79\r\nhi\r\n"
    )
    assert isinstance(events[0], PashrPos)
    assert [type(e) for e in events[1:]] == [BadSentence, BadSentence, BadSentence, TextLine]
    c = d.counts
    assert (c.sentences, c.bad, c.unsupported, c.text_lines) == (1, 2, 1, 1)


def test_replay_every_capture_as_one_stream() -> None:
    d = NmeaDecoder(OhprLayout(321))
    events = d.feed(b"\r\n".join(CAPTURES) + b"\r\n")
    good = [e for e in events if isinstance(e, SENTENCE_TYPES)]
    # every POS/GGA/VTG/ACK/NAK/SKP/PRT/HDT line plus the mask-321 OHPR; the 10-field OHPR
    # (other mask), the two $C lines and the bare CSV line are counted, not lost
    assert len(good) == 8 + 1 + 1
    assert d.counts.bad + d.counts.unsupported + d.counts.text_lines == 4


# ---- properties ---------------------------------------------------------------------------

_chunks = st.lists(st.integers(min_value=1, max_value=64), min_size=1, max_size=50)
_pieces = st.lists(
    st.one_of(
        st.sampled_from(CAPTURES),
        st.sampled_from([b"\r\n", b"\r", b"\n", b"\x00", b"$", b"*", b",", b" "]),
        st.binary(max_size=40),
        st.sampled_from(CAPTURES).map(lambda c: c[: len(c) // 2]),
    ),
    max_size=30,
)


def _feed_chunked(stream: bytes, sizes: list[int]) -> tuple[list[object], NmeaDecoder]:
    d = NmeaDecoder(max_line=128)
    out: list[object] = []
    i = 0
    k = 0
    while i < len(stream):
        n = sizes[k % len(sizes)]
        out += d.feed(stream[i : i + n])
        i += n
        k += 1
    out += d.flush()
    return out, d


@settings(max_examples=150, deadline=None)
@given(_pieces, _chunks)
def test_any_bytes_any_chunking_give_valid_sentences_or_counted_errors(
    pieces: list[bytes], sizes: list[int]
) -> None:
    stream = b"".join(pieces)
    whole, dw = _feed_chunked(stream, [len(stream) + 1])
    chunked, dc = _feed_chunked(stream, sizes)
    bytewise, db = _feed_chunked(stream, [1])
    assert whole == chunked == bytewise
    assert dw.counts == dc.counts == db.counts
    n_sent = sum(isinstance(e, SENTENCE_TYPES) for e in whole)
    n_bad = sum(isinstance(e, BadSentence) for e in whole)
    c = dw.counts
    assert c.sentences == n_sent and c.bad + c.unsupported == n_bad
    for e in whole:
        assert isinstance(e, (*SENTENCE_TYPES, BadSentence, TextLine))
        if isinstance(e, BadSentence):
            assert len(e.line) <= 128


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=200))
def test_parse_sentence_decodes_or_raises_the_declared_error(data: bytes) -> None:
    try:
        s = parse_sentence(data)
    except NmeaError:
        return
    assert isinstance(s, SENTENCE_TYPES)


@settings(max_examples=200, deadline=None)
@given(st.sampled_from(CAPTURES), st.integers(min_value=0, max_value=200), st.binary(max_size=3))
def test_corrupted_captures_never_crash(line: bytes, at: int, junk: bytes) -> None:
    at %= len(line)
    mutated = line[:at] + junk + line[at + 1 :]
    try:
        s = parse_sentence(mutated, OhprLayout(321))
    except NmeaError:
        return
    assert isinstance(s, SENTENCE_TYPES)
