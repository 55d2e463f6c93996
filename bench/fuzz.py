"""`make fuzz`: robustness figures for every decoder and for the MCC server on loopback.

Part 1 feeds ≥ 10⁶ generated inputs to each decoder — the protocol in both directions, NMEA (one
line and the stream decoder) and PURE (both directions) — and counts anything but the declared
error as a failure. Inputs are random bytes and mutations of valid frames (bit flips, interesting
bytes and floats, insertions, deletions, truncations, splices; NMEA also field-level edits with a
correct checksum, so the parsers and not only the checksum see them). Whatever decodes must
re-encode and decode again to the same value; chunked feeding must give the same result.

Part 2 runs the MCC server (plain, and mutual TLS) in a separate process: one client sends 1 MB of
random bytes and 10 000 mutated valid frames, reconnecting whenever the server closes after 0x07,
while a second client, which holds control, keeps doing Get mode round trips (its latency is
reported, before and during the attack). The robot state (waypoints, mode, position) and every
command reaching the robot are checked. Then unauthenticated clients (plain TCP, TLS without a
certificate, with another CA's certificate, with a certificate of the CA not on the allowlist)
try to command and read the TLS server.

    python -m bench.fuzz [--inputs N] [--seed S] [--workers W] [--quick]

Exit status 1 if any failure was found. Not part of `make test` (about a few minutes).
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import math
import multiprocessing as mp
import random
import ssl
import struct
import sys
import tempfile
import time
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from bench.table import print_table

# --------------------------------------------------------------------------- mutation engine

_INTERESTING_BYTES = (0x00, 0x01, 0x02, 0x07, 0x7F, 0x80, 0xFE, 0xFF)
_INTERESTING_F64 = [
    struct.pack("<d", v)
    for v in (math.nan, math.inf, -math.inf, -0.0, 1e308, -1e308, 5e-324, 90.0, 180.0, 1e9)
] + [b"\xff\xff\xff\xff\xff\xff\xff\xff", b"\x01\x00\x00\x00\x00\x00\xf0\x7f"]  # NaN payloads
_INTERESTING_F32 = [
    struct.pack("<f", v) for v in (math.nan, math.inf, -math.inf, -0.0, 3.4e38, 1e-45, 2.59)
] + [b"\xff\xff\xff\xff", b"\x01\x00\x80\x7f"]  # a quiet and a signalling NaN


def mutate(rng: random.Random, data: bytes, corpus: Sequence[bytes]) -> bytes:
    """1–4 random edits of `data` (may also splice in another frame of `corpus`)."""
    b = bytearray(data)
    for _ in range(rng.randint(1, 4)):
        op = rng.randrange(10)
        n = len(b)
        if op == 0 and n:  # flip a bit
            i = rng.randrange(n)
            b[i] ^= 1 << rng.randrange(8)
        elif op == 1 and n:  # random byte
            b[rng.randrange(n)] = rng.randrange(256)
        elif op == 2 and n:  # interesting byte
            b[rng.randrange(n)] = rng.choice(_INTERESTING_BYTES)
        elif op == 3:  # insert
            i = rng.randint(0, n)
            b[i:i] = rng.randbytes(rng.randint(1, 4))
        elif op == 4 and n:  # delete
            i = rng.randrange(n)
            del b[i : i + rng.randint(1, 4)]
        elif op == 5 and n:  # truncate
            del b[rng.randrange(n) :]
        elif op == 6 and n:  # duplicate a slice
            i = rng.randrange(n)
            j = min(n, i + rng.randint(1, 16))
            b[j:j] = b[i:j]
        elif op == 7 and n >= 8:  # an interesting f64
            i = rng.randrange(n - 7)
            b[i : i + 8] = rng.choice(_INTERESTING_F64)
        elif op == 8 and n >= 4:  # an interesting f32 / u32
            i = rng.randrange(n - 3)
            b[i : i + 4] = rng.choice(_INTERESTING_F32)
        else:  # splice with another valid frame
            other = rng.choice(corpus)
            cut = rng.randint(0, n)
            b = b[:cut] + other[rng.randint(0, len(other)) :]
    return bytes(b)


def generate(rng: random.Random, corpus: Sequence[bytes], max_random: int = 48) -> bytes:
    """One fuzz input: random bytes, a mutated frame, or several frames (some mutated)."""
    r = rng.random()
    if r < 0.2:
        return rng.randbytes(rng.randint(0, max_random))
    if r < 0.8:
        return mutate(rng, rng.choice(corpus), corpus)
    frames = [rng.choice(corpus) for _ in range(rng.randint(2, 4))]
    if r < 0.9:
        k = rng.randrange(len(frames))
        frames[k] = mutate(rng, frames[k], corpus)
    return b"".join(frames)


def _f32(rng: random.Random, lo: float = -1e6, hi: float = 1e6) -> float:
    return float(struct.unpack("<f", struct.pack("<f", rng.uniform(lo, hi)))[0])


# --------------------------------------------------------------------------- corpora


def protocol_requests(rng: random.Random) -> list[Any]:
    from altar.protocol import (
        Abort,
        AddWaypoint,
        Cancel,
        ClearWaypoints,
        GetMode,
        GetWaypoints,
        SetDifferential,
        SetMode,
        Subscribe,
    )

    def h() -> int:
        return rng.randint(1, 254)

    return [
        Subscribe(
            h(), rng.choice([0x10, 0x11, 0x04, 0x05, 0x06, 0x12, 0x13, 0x14, 0x15, 0x02]), 10
        ),
        Subscribe(h(), rng.randrange(256), rng.randrange(65536)),
        Cancel(h(), rng.choice([0x10, 0x13, 0x99])),
        SetMode(h(), rng.choice([1, 2, 3, 0, 9])),
        GetMode(h()),
        Abort(h()),
        SetDifferential(h(), _f32(rng, -3, 3), _f32(rng, -4, 4)),
        AddWaypoint(h(), rng.uniform(56.9, 57.1), rng.uniform(9.9, 10.1)),
        AddWaypoint(h(), rng.uniform(-90, 90), rng.uniform(-180, 180)),
        ClearWaypoints(h()),
        GetWaypoints(h(), rng.randrange(4), rng.randrange(8)),
    ]


def protocol_robot_packets(rng: random.Random) -> list[Any]:
    from altar.protocol import (
        AbortResponse,
        AddWaypointResponse,
        AimStatus,
        BatteryStatus,
        CancelResponse,
        ClearWaypointsResponse,
        DiagnosticsStatus,
        DifferentialStatus,
        GetModeResponse,
        GetWaypointsResponse,
        GpsStatus,
        GuidanceStatus,
        LocalisationStatus,
        MagnetometerStatus,
        PoseStatus,
        SetDifferentialResponse,
        SetModeResponse,
        SubscribeResponse,
        SystemErrorPacket,
    )

    def h() -> int:
        return rng.randint(1, 254)

    lat, lon = rng.uniform(56, 58), rng.uniform(9, 11)
    points = tuple((lat + i * 1e-4, lon) for i in range(rng.randint(0, 4)))
    return [
        *(
            cls(h(), rng.choice([0, 0, 1, 2, 3, 5, 6, 7]))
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
        GetModeResponse(h(), rng.choice([1, 2, 3]), 0),
        GetWaypointsResponse(h(), 1 if points else 0, len(points), points, 0),
        GpsStatus(lat, lon),
        MagnetometerStatus(rng.uniform(0, 360)),
        BatteryStatus(2, rng.randrange(101)),
        LocalisationStatus(rng.uniform(0, 360), lat, lon, rng.randrange(1 << 32)),
        DifferentialStatus(_f32(rng, -3, 3), _f32(rng, -4, 4)),
        GuidanceStatus(1, rng.randrange(32), rng.randrange(65536), _f32(rng), _f32(rng)),
        PoseStatus(lat, lon, rng.uniform(0, 360), _f32(rng, 0, 3), 3, rng.randrange(30)),
        AimStatus(lat, lon),
        DiagnosticsStatus(
            _f32(rng, 0, 0.2),
            rng.choice([math.nan, _f32(rng, -43200, 43200)]),
            math.nan,
            _f32(rng, -1, 1),
            _f32(rng, -1, 1),
            _f32(rng, 0.5, 1.1),
            _f32(rng, 0.9, 1.1),
            rng.randrange(32),
            rng.randrange(5),
        ),
        SystemErrorPacket(rng.choice([*range(1, 9), 0x0A])),
    ]


def pure_server_telegrams(rng: random.Random) -> list[Any]:
    from altar.pure import (
        Ack,
        BatteryPropertiesReply,
        BatteryStatus,
        DescriptionReply,
        DifferentialPropertiesReply,
        DifferentialStatus,
        DirectoryEntry,
        DirectoryReply,
        ErrorTelegram,
        IoCardPropertiesReply,
        IoCardStatus,
        LocalizationPropertiesReply,
        LocalizationStatus,
        NotificationReply,
        Subscription,
        TelemeterGeometry,
        TelemeterPropertiesReply,
        TelemeterStatus,
    )

    def h() -> int:
        return rng.randint(1, 0xFE)

    t = rng.randrange(1 << 40)
    return [
        DirectoryReply(tuple(DirectoryEntry(rng.randrange(20), i) for i in range(6)), h()),
        NotificationReply((Subscription(8, 10), Subscription(11, 1)), h()),
        IoCardPropertiesReply(9, 0, 22, 8, h()),
        TelemeterPropertiesReply(
            (TelemeterGeometry(*(_f32(rng, -5, 5) for _ in range(7))),) * 2, h()
        ),
        BatteryPropertiesReply(24.0, _f32(rng, 0, 100), rng.randrange(101), h()),
        LocalizationPropertiesReply(rng.uniform(-1e3, 1e3), 2.0, 0.5, 3, h()),
        DifferentialPropertiesReply(*(_f32(rng, -5, 5) for _ in range(13)), h()),
        DescriptionReply(rng.randrange(20), "RobuROC4 differential", h()),
        Ack(rng.choice([2, 3, 4, 5, 6]), rng.randrange(20), rng.randrange(4), b"\x01\x02", h()),
        ErrorTelegram(rng.randbytes(rng.randint(0, 8))),
        BatteryStatus(t, rng.randrange(4), rng.randrange(101)),
        LocalizationStatus(t, rng.uniform(-1e3, 1e3), rng.uniform(-1e3, 1e3), 1.0, 7),
        DifferentialStatus(t, *(_f32(rng, -3, 3) for _ in range(4))),
        TelemeterStatus(t, (_f32(rng, 0, 10), _f32(rng, 0, 10))),
        IoCardStatus(
            t,
            tuple(_f32(rng, 0, 30) for _ in range(9)),
            tuple(rng.random() < 0.5 for _ in range(22)),
        ),
    ]


def pure_client_telegrams(rng: random.Random) -> list[Any]:
    from altar.pure import (
        DifferentialCommand,
        GetProperties,
        IoCardCommand,
        OtherRequest,
        QueryDirectory,
        QueryIoCard,
        ReplaceLocalization,
        Subscribe,
    )

    def h() -> int:
        return rng.randint(1, 0xFE)

    return [
        GetProperties(rng.randrange(20), h()),
        QueryDirectory(rng.randrange(3), h()),
        QueryIoCard(rng.randrange(4), rng.randrange(-100, 100), h()),
        Subscribe(rng.randrange(20), rng.randrange(256), h()),
        ReplaceLocalization(rng.uniform(-1e3, 1e3), rng.uniform(-1e3, 1e3), 0.5, 1337, h()),
        DifferentialCommand(_f32(rng, -2, 2), _f32(rng, -5, 5)),
        IoCardCommand((), tuple(rng.random() < 0.5 for _ in range(8))),
        OtherRequest(rng.randint(7, 255), rng.randrange(65536), rng.randbytes(3), h()),
    ]


_NMEA_TOKENS = (
    "",
    "0",
    "-1",
    "1e999",
    "nan",
    "inf",
    "-0.0",
    "99999999999",
    "4717.96",
    "18000.0",
    "9000.0",
    "235960.00",
    "240000",
    "311299",
    "N",
    "S",
    "E",
    "W",
    "M",
    "T",
    "K",
    "A",
    "V",
    "R",
    "x",
    "..",
    "1.2.3",
    "+5",
    " 7",
    "0x10",
    "١٢",
)


def nmea_lines(rng: random.Random) -> list[bytes]:
    """Valid lines: the captures of tests/data plus generated sentences."""
    from altar.nmea import frame

    here = Path(__file__).resolve().parents[1] / "tests" / "data"
    lines = [
        line
        for f in sorted(here.glob("*.nmea"))
        for line in f.read_bytes().split(b"\r\n")
        if line.startswith(b"$")
    ]
    lat = f"{rng.randint(0, 89):02d}{rng.uniform(0, 60):09.6f}"
    lon = f"{rng.randint(0, 179):03d}{rng.uniform(0, 60):09.6f}"
    bodies = [
        f"PASHR,POS,3,12,123519.00,{lat},N,{lon},E,45.1,,{rng.uniform(0, 360):.1f},0.5,0.0,1.2,"
        "0.8,1.0,0.7,Hp23",
        f"GPGGA,123519.00,{lat},N,{lon},E,4,12,0.9,45.1,M,47.0,M,1.0,0001",
        f"GPRMC,123519.00,A,{lat},N,{lon},E,0.5,{rng.uniform(0, 360):.1f},140624,,,R",
        f"GPVTG,{rng.uniform(0, 360):.2f},T,,M,0.50,N,0.93,K,R",
        f"HCHDT,{rng.uniform(0, 360):.1f},T",
        f"OHPR {rng.uniform(0, 360):.1f},2.5,-14.0,28.4,107971.90,-79328.18,173.28,0.045,-0.245,"
        "0.978,",
    ]
    return [*lines, *(frame(b).rstrip(b"\r\n") for b in bodies)]


def mutate_nmea(rng: random.Random, line: bytes, corpus: Sequence[bytes]) -> bytes:
    """Field-level edits of a sentence, re-framed with a correct checksum (mostly)."""
    from altar.nmea import frame

    text = line.decode("ascii", "replace")
    star = text.rfind("*")
    body = text[1:star] if text.startswith("$") and star > 0 else text
    sep = " " if body.startswith("OHPR ") else ","
    head, _, rest = body.partition(" ") if sep == " " else ("", "", body)
    fields = rest.split(",")
    for _ in range(rng.randint(1, 3)):
        op = rng.randrange(5)
        i = rng.randrange(len(fields)) if fields else 0
        if op == 0 and fields:
            fields[i] = rng.choice(_NMEA_TOKENS)
        elif op == 1 and fields:
            fields[i] = "".join(chr(rng.randint(0x20, 0x7E)) for _ in range(rng.randint(0, 6)))
        elif op == 2 and fields:
            del fields[i]
        elif op == 3:
            fields.insert(i, rng.choice(_NMEA_TOKENS))
        elif fields:  # digit edits inside a numeric field
            f = list(fields[i])
            if f:
                f[rng.randrange(len(f))] = rng.choice("0123456789.-")
            fields[i] = "".join(f)
    new = ",".join(fields)
    new_body = f"{head} {new}" if head else new
    try:
        out = frame(new_body).rstrip(b"\r\n")
    except UnicodeEncodeError:
        out = b"$" + new_body.encode("utf-8", "replace") + b"*00"
    return out if rng.random() < 0.9 else mutate(rng, out, corpus)


# --------------------------------------------------------------------------- decoder targets


@dataclass
class Tally:
    inputs: int = 0
    decoded: int = 0  # at least one packet / a telegram / a sentence
    declared: int = 0  # the declared error
    failures: int = 0  # any other exception, or an inconsistency
    samples: list[str] = field(default_factory=list)
    seconds: float = 0.0

    def fail(self, what: str, data: bytes) -> None:
        self.failures += 1
        if len(self.samples) < 5:
            self.samples.append(f"{what} on input {data.hex()}")

    def merge(self, other: Tally) -> None:
        self.inputs += other.inputs
        self.decoded += other.decoded
        self.declared += other.declared
        self.failures += other.failures
        self.samples = (self.samples + other.samples)[:5]
        self.seconds += other.seconds


def _protocol_check(decoder_cls: type, data: bytes) -> tuple[str, Any]:
    """Decode data whole; returns ('ok', packets) or ('declared', error)."""
    from altar.protocol import ProtocolError, encode

    d = decoder_cls()
    packets: list[Any] = []
    try:
        d.feed(data)
        while (p := d.next_packet()) is not None:
            packets.append(p)
        d.end_of_stream()
    except ProtocolError as e:
        return "declared", (packets, e.offset, d.offset)
    consumed = sum(len(encode(p)) for p in packets)
    if consumed != d.offset:
        raise AssertionError(f"re-encoded {consumed} bytes, decoder consumed {d.offset}")
    return "ok", (packets, None, d.offset)


def _protocol_target(direction: str) -> Callable[[random.Random, int, Tally], None]:
    def run(rng: random.Random, n: int, tally: Tally) -> None:
        from altar.protocol import ProtocolError, RequestDecoder, RobotPacketDecoder, encode

        cls = RequestDecoder if direction == "requests" else RobotPacketDecoder
        make = protocol_requests if direction == "requests" else protocol_robot_packets
        corpus = [encode(p) for _ in range(40) for p in make(rng)]
        for _ in range(n):
            data = generate(rng, corpus)
            tally.inputs += 1
            try:
                kind, (packets, err_at, _) = _protocol_check(cls, data)
            except Exception as e:
                tally.fail(f"{type(e).__name__}: {e}", data)
                continue
            if kind == "declared":
                tally.declared += 1
            else:
                tally.decoded += 1
            try:
                for p in packets:  # round trip of what decoded (repr: NaN-safe, exact floats)
                    d = cls()
                    d.feed(encode(p))
                    again = d.next_packet()
                    if repr(again) != repr(p):
                        raise AssertionError(f"{p!r} re-decoded as {again!r}")
                if rng.random() < 0.05:  # the same result byte by byte
                    d = cls()
                    got: list[Any] = []
                    err = None
                    try:
                        for i in range(len(data)):
                            d.feed(data[i : i + 1])
                            while (p := d.next_packet()) is not None:
                                got.append(p)
                        d.end_of_stream()
                    except ProtocolError as e:
                        err = e.offset
                    if repr(got) != repr(packets) or err != err_at:
                        raise AssertionError("byte-by-byte decoding differs from whole")
            except Exception as e:
                tally.fail(f"{type(e).__name__}: {e}", data)

    return run


def _pure_target(direction: str) -> Callable[[random.Random, int, Tally], None]:
    def run(rng: random.Random, n: int, tally: Tally) -> None:
        from altar.pure import PureDecodeError, decode_client, decode_server

        decode = decode_server if direction == "server" else decode_client
        make = pure_server_telegrams if direction == "server" else pure_client_telegrams
        corpus = [t.encode() for _ in range(30) for t in make(rng)]
        for _ in range(n):
            data = generate(rng, corpus, 64)
            tally.inputs += 1
            try:
                msg = decode(data)
            except PureDecodeError:
                tally.declared += 1
                continue
            except Exception as e:
                tally.fail(f"{type(e).__name__}: {e}", data)
                continue
            tally.decoded += 1
            try:
                again = decode(msg.encode())
                if repr(again) != repr(msg):
                    raise AssertionError(f"{msg!r} re-decoded as {again!r}")
            except Exception as e:
                tally.fail(f"round trip {type(e).__name__}: {e}", data)

    return run


def _nmea_line_target(rng: random.Random, n: int, tally: Tally) -> None:
    from altar.nmea import NmeaError, parse_sentence

    corpus = [line for _ in range(20) for line in nmea_lines(rng)]
    for _ in range(n):
        r = rng.random()
        if r < 0.6:
            data = mutate_nmea(rng, rng.choice(corpus), corpus)
        elif r < 0.9:
            data = mutate(rng, rng.choice(corpus), corpus)
        else:
            data = rng.randbytes(rng.randint(0, 100))
        tally.inputs += 1
        try:
            parse_sentence(data)
        except NmeaError:
            tally.declared += 1
        except Exception as e:
            tally.fail(f"{type(e).__name__}: {e}", data)
        else:
            tally.decoded += 1


def _nmea_stream_target(rng: random.Random, n: int, tally: Tally) -> None:
    """NmeaDecoder.feed/flush raise nothing: bad lines come out as BadSentence events."""
    from altar.nmea import BadSentence, NmeaDecoder

    corpus = [line for _ in range(20) for line in nmea_lines(rng)]
    ends = (b"\r\n", b"\n", b"\r", b"")
    for _ in range(n):
        parts = []
        for _ in range(rng.randint(1, 3)):
            r = rng.random()
            if r < 0.5:
                parts.append(mutate_nmea(rng, rng.choice(corpus), corpus))
            elif r < 0.8:
                parts.append(mutate(rng, rng.choice(corpus), corpus))
            else:
                parts.append(rng.randbytes(rng.randint(0, 80)))
            parts.append(rng.choice(ends))
        data = b"".join(parts)
        tally.inputs += 1
        try:
            dec = NmeaDecoder()
            cut = rng.randint(0, len(data))
            events = dec.feed(data[:cut]) + dec.feed(data[cut:]) + dec.flush()
        except Exception as e:
            tally.fail(f"{type(e).__name__}: {e}", data)
            continue
        if any(not isinstance(ev, BadSentence) for ev in events):
            tally.decoded += 1
        else:
            tally.declared += 1


TARGETS: dict[str, tuple[str, Callable[[random.Random, int, Tally], None]]] = {
    "protocol requests (RequestDecoder)": ("ProtocolError", _protocol_target("requests")),
    "protocol robot packets (RobotPacketDecoder)": (
        "ProtocolError",
        _protocol_target("robot"),
    ),
    "NMEA one line (parse_sentence)": ("NmeaError", _nmea_line_target),
    "NMEA stream (NmeaDecoder)": ("none (BadSentence events)", _nmea_stream_target),
    "PURE decode_server": ("PureDecodeError", _pure_target("server")),
    "PURE decode_client": ("PureDecodeError", _pure_target("client")),
}


def _decoder_job(job: tuple[str, int, int]) -> tuple[str, Tally]:
    name, seed, n = job
    rng = random.Random(seed)
    tally = Tally()
    t0 = time.perf_counter()
    TARGETS[name][1](rng, n, tally)
    tally.seconds = time.perf_counter() - t0
    return name, tally


def fuzz_decoders(n_inputs: int, seed: int, workers: int) -> dict[str, Tally]:
    chunk = max(1, min(50_000, n_inputs // 4))
    jobs = []
    for t, name in enumerate(TARGETS):
        done = 0
        k = 0
        while done < n_inputs:
            m = min(chunk, n_inputs - done)
            jobs.append((name, seed * 1_000_003 + t * 10_007 + k, m))
            done += m
            k += 1
    totals = {name: Tally() for name in TARGETS}
    ctx = mp.get_context("spawn")
    with ctx.Pool(workers) as pool:
        for name, tally in pool.imap_unordered(_decoder_job, jobs):
            totals[name].merge(tally)
    return totals


# --------------------------------------------------------------------------- the server process


def _recording_robot_class() -> type:
    from altar.fake_robot import FakeRobot

    class RecordingRobot(FakeRobot):
        """FakeRobot that counts every command and well-formed request reaching it."""

        def __init__(self) -> None:
            super().__init__()
            self.calls: Counter[str] = Counter()

        def set_mode(self, mode: Any) -> Any:
            self.calls["set_mode"] += 1
            return super().set_mode(mode)

        def abort(self) -> None:
            self.calls["abort"] += 1
            super().abort()

        def drive(self, linear_mps: float, angular_radps: float) -> Any:
            self.calls["drive"] += 1
            return super().drive(linear_mps, angular_radps)

        def add_waypoint(self, lat_deg: float, lon_deg: float) -> Any:
            self.calls["add_waypoint"] += 1
            return super().add_waypoint(lat_deg, lon_deg)

        def clear_waypoints(self) -> None:
            self.calls["clear_waypoints"] += 1
            super().clear_waypoints()

        def heard_from_mcc(self) -> None:
            self.calls["requests"] += 1
            super().heard_from_mcc()

        def report(self) -> dict[str, Any]:
            s = self.state
            return {
                "mode": int(self.mode()),
                "waypoints": tuple(self.waypoints()),
                "position": (round(s.x_m, 9), round(s.y_m, 9), round(s.heading_rad, 9)),
                "calls": dict(self.calls),
            }

    return RecordingRobot


def _server_process(conn: Any, keys: str) -> None:
    import logging

    # Every intruder's refusal is logged (one warning per connection): here they are the point
    # of the run and would bury the tables.
    logging.getLogger("altar.server").setLevel(logging.ERROR)
    asyncio.run(_serve(conn, Path(keys)))


async def _serve(conn: Any, keys: Path) -> None:
    from altar.server import MccServer
    from altar.tls import server_context

    cls = _recording_robot_class()
    plain_robot, tls_robot = cls(), cls()
    plain = MccServer(plain_robot, "127.0.0.1", 0)
    secure = MccServer(
        tls_robot, "127.0.0.1", 0, ssl=server_context(keys, allowed_clients=frozenset({"mcc"}))
    )
    await plain.start()
    await secure.start()
    conn.send((plain.port, secure.port))
    loop = asyncio.get_running_loop()
    while True:
        msg = await loop.run_in_executor(None, conn.recv)
        if msg == "stop":
            break
        robot, server = (plain_robot, plain) if msg.endswith("plain") else (tls_robot, secure)
        if msg.startswith("mark"):
            robot.calls.clear()
        report = robot.report()
        report["clients"] = server.client_count
        report["admitted"] = len(server.connection_stats())  # past the handshake + allowlist
        report["refused_clients"] = server.refused_clients
        conn.send(report)
    await plain.close()
    await secure.close()


# --------------------------------------------------------------------------- the working client

ROUTE = ((57.0147, 9.9860), (57.0150, 9.9860), (57.0152, 9.9864))


def _good_client_process(port: int, conn: Any) -> None:
    asyncio.run(_good_client(port, conn))


async def _good_client(port: int, conn: Any) -> None:
    """Take control, load ROUTE, then Get mode round trips at ~200 Hz until told to stop."""
    from altar.client import MccClient

    loop = asyncio.get_running_loop()
    stop = asyncio.Event()
    mcc = await MccClient.connect("127.0.0.1", port, keepalive_s=None)
    await mcc.clear_waypoints()  # takes control: the garbage client can command nothing
    for lat, lon in ROUTE:
        await mcc.add_waypoint(lat, lon)
    conn.send("ready")
    loop.run_in_executor(None, lambda: (conn.recv(), loop.call_soon_threadsafe(stop.set)))
    samples: list[tuple[float, float]] = []
    errors = 0
    while not stop.is_set():
        t0 = time.monotonic()
        try:
            await asyncio.wait_for(mcc.get_mode(), 2.0)
            samples.append((t0, time.monotonic() - t0))
        except Exception:
            errors += 1
            with contextlib.suppress(Exception):
                await mcc.close()
            mcc = await MccClient.connect("127.0.0.1", port, keepalive_s=None)
        await asyncio.sleep(max(0.0, 0.005 - (time.monotonic() - t0)))
    mode = await mcc.get_mode()
    points = (await mcc.get_waypoints()).points
    await mcc.close()
    conn.send({"samples": samples, "errors": errors, "mode": int(mode), "waypoints": points})


# --------------------------------------------------------------------------- the garbage client


@dataclass
class Garbage:
    sent_bytes: int = 0
    frames: int = 0
    connections: int = 0
    closes_after_0x07: int = 0
    other_closes: int = 0
    responses: Counter[int] = field(default_factory=Counter)  # error byte → count
    statuses: int = 0
    system_errors: Counter[int] = field(default_factory=Counter)


class _GarbageConnection:
    def __init__(self, port: int, g: Garbage) -> None:
        self.port, self.g = port, g
        self.reader: asyncio.StreamReader | None = None
        self.writer: asyncio.StreamWriter | None = None
        self.closed = asyncio.Event()
        self.activity = asyncio.Event()
        self.task: asyncio.Task[None] | None = None
        self.saw_07 = False

    async def ensure(self) -> None:
        if self.writer is not None and not self.closed.is_set():
            return
        await self.drop()
        self.reader, self.writer = await asyncio.open_connection("127.0.0.1", self.port)
        self.closed = asyncio.Event()
        self.saw_07 = False
        self.g.connections += 1
        self.task = asyncio.create_task(self._read())

    async def _read(self) -> None:
        from altar.protocol import ProtocolError, Response, RobotPacketDecoder, SystemErrorPacket

        assert self.reader is not None
        dec = RobotPacketDecoder()
        try:
            while data := await self.reader.read(65536):
                dec.feed(data)
                for p in dec:
                    if isinstance(p, SystemErrorPacket):
                        self.g.system_errors[p.code] += 1
                        self.saw_07 = self.saw_07 or p.code == 0x07
                    elif isinstance(p, Response):
                        self.g.responses[p.error] += 1
                    else:
                        self.g.statuses += 1
                self.activity.set()
        except (ConnectionError, OSError, ProtocolError):
            pass
        if self.saw_07:
            self.g.closes_after_0x07 += 1
        else:
            self.g.other_closes += 1
        self.closed.set()
        self.activity.set()

    async def send(self, data: bytes) -> None:
        await self.ensure()
        assert self.writer is not None
        self.activity.clear()
        try:
            self.writer.write(data)
            await self.writer.drain()
            self.g.sent_bytes += len(data)
        except (ConnectionError, OSError):
            self.closed.set()

    async def wait(self, timeout_s: float) -> None:
        """Until the server answered or closed, or timeout_s passed (an unfinished frame)."""
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(self.activity.wait(), timeout_s)
            if self.saw_07:  # the server closes right after: send nothing more on this one
                await asyncio.wait_for(self.closed.wait(), 1.0)

    async def drop(self) -> None:
        if self.writer is not None:
            self.writer.close()
            with contextlib.suppress(ConnectionError, OSError):
                await self.writer.wait_closed()
        if self.task is not None:
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await asyncio.wait_for(self.task, 1.0)
        self.writer = self.task = None


async def _garbage(
    port: int, rng: random.Random, n_bytes: int, n_frames: int
) -> tuple[Garbage, Garbage]:
    """(mutated-frame figures, random-byte figures)."""
    from altar.protocol import encode

    g = Garbage()
    c = _GarbageConnection(port, g)
    sent = 0
    while sent < n_bytes:
        chunk = rng.randbytes(min(rng.randint(64, 8192), n_bytes - sent))
        await c.send(chunk)
        sent += len(chunk)
        await c.wait(0.05)
    random_part = Garbage(**vars(g))
    random_part.responses, random_part.system_errors = (
        Counter(g.responses),
        Counter(g.system_errors),
    )
    corpus = [encode(p) for _ in range(50) for p in protocol_requests(rng)]
    for _ in range(n_frames):
        frame = mutate(rng, rng.choice(corpus), corpus)
        await c.send(frame)
        g.frames += 1
        await c.wait(0.005)
    await c.drop()
    return _diff(g, random_part), random_part


def _diff(total: Garbage, first: Garbage) -> Garbage:
    return Garbage(
        total.sent_bytes - first.sent_bytes,
        total.frames - first.frames,
        total.connections - first.connections,
        total.closes_after_0x07 - first.closes_after_0x07,
        total.other_closes - first.other_closes,
        total.responses - first.responses,
        total.statuses - first.statuses,
        total.system_errors - first.system_errors,
    )


# --------------------------------------------------------------------------- unauthenticated


async def _intrude(port: int, ctx: ssl.SSLContext | None, extra: bytes) -> tuple[int, bool]:
    """Try to command and read; (bytes of application data received, handshake failed)."""
    from altar.protocol import (
        AddWaypoint,
        ClearWaypoints,
        GetMode,
        GetWaypoints,
        Mode,
        SensorId,
        SetDifferential,
        SetMode,
        Subscribe,
        encode,
    )

    payload = b"".join(
        encode(p)
        for p in (
            ClearWaypoints(1),
            AddWaypoint(2, 57.02, 9.99),
            SetMode(3, int(Mode.CALIBRATE)),
            SetDifferential(4, 1.0, 0.5),
            Subscribe(5, int(SensorId.POSE), 1),
            GetWaypoints(6, 0, 0),
            GetMode(7),
        )
    )
    try:
        if ctx is None:
            reader, writer = await asyncio.open_connection("127.0.0.1", port)
        else:
            reader, writer = await asyncio.wait_for(
                asyncio.open_connection("127.0.0.1", port, ssl=ctx, server_hostname="127.0.0.1"),
                3.0,
            )
    except (ssl.SSLError, ConnectionError, OSError, TimeoutError):
        return 0, True
    got = 0
    try:
        writer.write(payload + extra)
        await writer.drain()
        deadline = time.monotonic() + 0.3
        while (left := deadline - time.monotonic()) > 0:
            data = await asyncio.wait_for(reader.read(65536), left)
            if not data:
                break
            got += len(data) if ctx is not None else _non_tls_bytes(data)
    except (TimeoutError, ssl.SSLError, ConnectionError, OSError):
        pass
    finally:
        writer.close()
        with contextlib.suppress(ssl.SSLError, ConnectionError, OSError):
            await writer.wait_closed()
    return got, False


def _non_tls_bytes(data: bytes) -> int:
    """Bytes of `data` outside TLS records (a TLS server answers plain TCP with an alert)."""
    i = 0
    while i + 5 <= len(data) and 0x14 <= data[i] <= 0x17 and data[i + 1] == 0x03:
        i += 5 + int.from_bytes(data[i + 3 : i + 5], "big")
    return max(0, len(data) - i)


def _attacker(cert: tuple[Path, Path] | None, verify: Path | None) -> ssl.SSLContext:
    ctx = ssl.SSLContext(ssl.PROTOCOL_TLS_CLIENT)
    if verify is None:
        ctx.check_hostname = False
        ctx.verify_mode = ssl.CERT_NONE
    else:
        ctx.load_verify_locations(cafile=verify)
    if cert is not None:
        ctx.load_cert_chain(*cert)
    return ctx


def _intruders(keys: Path, other: Path) -> dict[str, Callable[[], ssl.SSLContext | None]]:
    from altar.tls import CA_CERT, client_paths

    return {
        "plain TCP to the TLS port": lambda: None,
        "TLS, no client certificate": lambda: _attacker(None, keys / CA_CERT),
        "TLS, no certificate, no verification": lambda: _attacker(None, None),
        "TLS, certificate of another CA": lambda: _attacker(
            client_paths(other, "mcc"), keys / CA_CERT
        ),
        "TLS, the CA's certificate not on the allowlist": lambda: _attacker(
            client_paths(keys, "intruder"), keys / CA_CERT
        ),
    }


async def _intrude_many(
    port: int, make: Callable[[], ssl.SSLContext | None], attempts: int, rng: random.Random
) -> int:
    """`attempts` connections of one kind of intruder; the bytes of answers they got."""
    from altar.protocol import encode

    corpus = [encode(p) for _ in range(10) for p in protocol_requests(rng)]
    received = 0
    for _ in range(attempts):
        extra = b"".join(mutate(rng, rng.choice(corpus), corpus) for _ in range(5))
        got, _ = await _intrude(port, make(), extra)
        received += got
    return received


# --------------------------------------------------------------------------- part 2 driver


def _percentile(values: Sequence[float], q: float) -> float:
    if not values:
        return math.nan
    s = sorted(values)
    return s[min(len(s) - 1, max(0, math.ceil(q * len(s)) - 1))]


def fuzz_network(seed: int, n_bytes: int, n_frames: int, attempts: int, idle_s: float) -> bool:
    """Part 2; prints its tables and returns True if every check passed."""
    from altar.tls import add_mcc, client_context, init_keys

    ok = True
    rng = random.Random(seed)
    ctx = mp.get_context("spawn")
    with tempfile.TemporaryDirectory(prefix="altar-fuzz-") as tmp:
        keys, other = Path(tmp) / "keys", Path(tmp) / "other"
        init_keys(keys)
        add_mcc(keys, "intruder")
        init_keys(other)
        server_end, here = ctx.Pipe()
        server = ctx.Process(target=_server_process, args=(server_end, str(keys)), daemon=True)
        server.start()
        try:
            plain_port, tls_port = here.recv()
            client_end, client_here = ctx.Pipe()
            good = ctx.Process(
                target=_good_client_process, args=(plain_port, client_end), daemon=True
            )
            good.start()
            if not client_here.poll(30.0) or client_here.recv() != "ready":
                raise RuntimeError("the working client did not start")
            here.send("mark plain")
            before = here.recv()
            time.sleep(idle_s)  # the working client alone: its baseline latency
            t_attack = time.monotonic()
            g_frames, g_random = asyncio.run(_garbage(plain_port, rng, n_bytes, n_frames))
            t_end = time.monotonic()
            time.sleep(0.2)
            here.send("report plain")
            after = here.recv()
            client_here.send("stop")
            if not client_here.poll(30.0):
                raise RuntimeError("the working client did not answer")
            good_report = client_here.recv()
            good.join(10.0)

            # TLS: an authorised client loads the route and leaves (nobody holds control).
            async def load_route() -> None:
                from altar.client import MccClient

                async with await MccClient.connect(
                    "127.0.0.1", tls_port, ssl=client_context(keys), keepalive_s=None
                ) as mcc:
                    for lat, lon in ROUTE:
                        await mcc.add_waypoint(lat, lon)

            asyncio.run(load_route())
            time.sleep(0.1)
            here.send("mark tls")
            tls_before = here.recv()
            t_tls = time.perf_counter()
            rows = []
            last = tls_before
            for kind, make in _intruders(keys, other).items():
                received = asyncio.run(_intrude_many(tls_port, make, attempts, rng))
                here.send("report tls")
                now = here.recv()
                requests = now["calls"].get("requests", 0) - last["calls"].get("requests", 0)
                commands = sum(v for k, v in now["calls"].items() if k != "requests") - sum(
                    v for k, v in last["calls"].items() if k != "requests"
                )
                rows.append(
                    [
                        kind,
                        attempts,
                        now["admitted"] - last["admitted"],
                        received,
                        requests,
                        commands,
                    ]
                )
                last = now
            t_tls = time.perf_counter() - t_tls
            tls_after = last
            alive = server.is_alive()
            here.send("stop")
            server.join(10.0)
        finally:
            if server.is_alive():
                server.terminate()

    samples = good_report["samples"]
    idle = [lat for t, lat in samples if t < t_attack]
    attack = [lat for t, lat in samples if t_attack <= t < t_end]
    print_table(
        "Garbage from one client over loopback TCP (the server closes after 0x07; it reconnects)",
        [
            "input",
            "bytes sent",
            "frames",
            "connections",
            "closed after 0x07",
            "requests answered",
            "refused 0x05 (control)",
            "accepted",
            "other error codes",
            "statuses",
        ],
        [
            [
                name,
                g.sent_bytes,
                g.frames if g.frames else "-",
                g.connections,
                g.closes_after_0x07,
                sum(g.responses.values()),
                g.responses[0x05],
                g.responses[0x00],
                sum(v for k, v in g.responses.items() if k not in (0x00, 0x05)),
                g.statuses,
            ]
            for name, g in (("random bytes", g_random), ("mutated valid frames", g_frames))
        ],
    )
    print()
    print_table(
        "The second client (holding control): Get mode round trips, ms",
        ["phase", "round trips", "p50", "p99", "max", "errors"],
        [
            [
                name,
                len(v),
                1e3 * _percentile(v, 0.5),
                1e3 * _percentile(v, 0.99),
                1e3 * max(v, default=math.nan),
                good_report["errors"] if name == "during the attack" else 0,
            ]
            for name, v in (("alone", idle), ("during the attack", attack))
        ],
    )
    print()
    calls = after["calls"]
    commands = {k: v for k, v in calls.items() if k != "requests"}
    unchanged = (
        before["mode"] == after["mode"]
        and before["waypoints"] == after["waypoints"] == ROUTE
        and before["position"] == after["position"]
        and good_report["waypoints"] == ROUTE
        and good_report["mode"] == before["mode"]
    )
    applied = sum(v for k, v in commands.items() if k != "abort")
    print_table(
        "Robot state (plain server) before and after the garbage",
        ["figure", "before", "after"],
        [
            ["mode", before["mode"], after["mode"]],
            ["waypoints", len(before["waypoints"]), len(after["waypoints"])],
            ["position x, y m; heading rad", before["position"], after["position"]],
            ["well-formed requests (both clients)", "-", calls.get("requests", 0)],
            ["commands applied (mode, drive, waypoints)", "-", applied],
            ["Abort (never refused; robot already stopped)", "-", commands.get("abort", 0)],
            ["server alive", "-", alive],
        ],
    )
    print()
    failures = []
    if not unchanged:
        failures.append("the robot state changed")
    if applied:
        failures.append(f"{applied} garbage commands were applied: {commands}")
    if not alive:
        failures.append("the server died")
    if good_report["errors"]:
        failures.append(f"the working client lost {good_report['errors']} round trips")

    tls_calls = tls_after["calls"]
    tls_unchanged = (
        tls_before["waypoints"] == tls_after["waypoints"] == ROUTE
        and tls_before["mode"] == tls_after["mode"]
        and tls_before["position"] == tls_after["position"]
    )
    print_table(
        f"Unauthenticated clients against the TLS server ({t_tls:.1f} s), each sending 4 "
        "commands, a subscription, 2 reads and 5 mutated frames",
        [
            "client",
            "attempts",
            "admitted by the server",
            "bytes of answers",
            "requests reaching the robot",
            "commands applied",
        ],
        [*rows, ["total", *(sum(r[i] for r in rows) for i in range(1, 6))]],
    )
    n_commands = 4 * sum(r[1] for r in rows)
    refused = n_commands if not tls_calls and tls_unchanged else 0
    print(
        f"Commands refused: {refused}/{n_commands} ({100.0 * refused / max(n_commands, 1):.0f} %); "
        f"requests reaching the robot: {tls_calls.get('requests', 0)}; clients refused by the "
        f"allowlist: {tls_after['refused_clients']}; robot state unchanged: {tls_unchanged}."
    )
    if tls_calls or not tls_unchanged or any(r[2] or r[3] or r[4] or r[5] for r in rows):
        failures.append(f"an unauthenticated client got through: {tls_calls}, {rows}")
    for f in failures:
        print(f"FAILURE: {f}")
        ok = False
    return ok


# --------------------------------------------------------------------------- main


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m bench.fuzz", description=__doc__.split("\n\n")[0])
    p.add_argument("--inputs", type=int, default=1_000_000, help="inputs per decoder (1e6)")
    p.add_argument("--seed", type=int, default=2011)
    p.add_argument("--workers", type=int, default=2, help="processes for part 1 (2)")
    p.add_argument("--bytes", type=int, default=1 << 20, help="random bytes to the server (1 MB)")
    p.add_argument("--frames", type=int, default=10_000, help="mutated frames to the server")
    p.add_argument("--attempts", type=int, default=40, help="connections per intruder kind")
    p.add_argument("--quick", action="store_true", help="tiny counts (a smoke test)")
    args = p.parse_args(argv)
    if args.quick:
        args.inputs, args.bytes, args.frames, args.attempts = 2_000, 20_000, 200, 2
    t0 = time.perf_counter()
    totals = fuzz_decoders(args.inputs, args.seed, args.workers)
    rows = []
    ok = True
    for name, t in totals.items():
        rows.append(
            [
                name,
                t.inputs,
                t.decoded,
                t.declared,
                TARGETS[name][0],
                t.failures,
                t.inputs / t.seconds if t.seconds else math.nan,
            ]
        )
    print_table(
        f"Decoders: generated inputs, {args.workers} processes, {time.perf_counter() - t0:.0f} s",
        ["decoder", "inputs", "decoded", "declared error", "declared", "failures", "inputs/s"],
        rows,
    )
    for name, t in totals.items():
        for s in t.samples:
            print(f"FAILURE {name}: {s}")
        ok = ok and t.failures == 0
    print()
    t1 = time.perf_counter()
    ok = fuzz_network(args.seed, args.bytes, args.frames, args.attempts, 1.0) and ok
    print(
        f"\nnetwork part {time.perf_counter() - t1:.0f} s; total {time.perf_counter() - t0:.0f} s"
    )
    print("fuzz: all checks passed" if ok else "fuzz: FAILURES (see above)")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
