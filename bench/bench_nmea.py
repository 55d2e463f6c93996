"""NMEA parsing throughput: altar.nmea against pynmeagps on the same lines, same run."""

from __future__ import annotations

import io
from pathlib import Path

from pynmeagps import NMEAReader

from altar.nmea import NmeaDecoder, parse_sentence
from bench.table import print_table, rate

DATA = Path(__file__).parents[1] / "tests" / "data"
# Lines both parsers understand (pynmeagps rejects the OS5000 $OHPR checksum).
LINES = [
    line + b"\r\n"
    for line in (DATA / "mb100_manual_and_roburoc4.nmea").read_bytes().split(b"\r\n")
    if line.startswith((b"$PASHR,POS", b"$GPGGA", b"$GPVTG"))
] + [b"$HCHDT,212.4,T*2C\r\n"]
REPEAT = 500
BATCH = LINES * REPEAT
STREAM = b"".join(BATCH)


def _ours_lines() -> int:
    for line in BATCH:
        parse_sentence(line)
    return len(BATCH)


def _theirs_lines() -> int:
    for line in BATCH:
        NMEAReader.parse(line)
    return len(BATCH)


def _ours_stream() -> int:
    d = NmeaDecoder()
    n = 0
    for i in range(0, len(STREAM), 4096):
        n += len(d.feed(STREAM[i : i + 4096]))
    return n


def _theirs_stream() -> int:
    reader = NMEAReader(io.BytesIO(STREAM))
    return sum(1 for _ in reader)


def main() -> None:
    assert _ours_stream() == _theirs_stream() == len(BATCH)
    rows = []
    results = {}
    for name, fn in [
        ("altar parse_sentence (per line)", _ours_lines),
        ("pynmeagps NMEAReader.parse (per line)", _theirs_lines),
        ("altar NmeaDecoder.feed (4 KiB chunks)", _ours_stream),
        ("pynmeagps NMEAReader (stream)", _theirs_stream),
    ]:
        results[name] = rate(fn, repeats=5)
    base_line = results["pynmeagps NMEAReader.parse (per line)"][1]
    base_stream = results["pynmeagps NMEAReader (stream)"][1]
    for name, (lo, med, hi) in results.items():
        base = base_line if "per line" in name else base_stream
        rows.append((name, lo, med, hi, med / base))
    print_table(
        f"NMEA sentences parsed per second ({len(LINES)} kinds × {REPEAT}: POS, GGA, VTG, HDT)",
        ("parser", "min /s", "median /s", "max /s", "× pynmeagps"),
        rows,
    )
