"""`altar nmea decode`: NMEA lines (file or stdin) → one JSON object per line."""

from __future__ import annotations

import argparse
import json
import sys
from typing import IO, Any

from altar.nmea import BadSentence, DecoderEvent, NmeaDecoder, OhprLayout, TextLine, to_record
from altar.nmea.ohpr import FIELD_NAMES

_EPILOG = f"""\
Output keys: "type" (PASHR_POS, OHPR, GGA, RMC, VTG, HDT, PASHR_<reply>), "talker" for
standard sentences, lat/lon in decimal degrees, speed_mps, course_deg, heading_deg, alt_m,
utc (HH:MM:SS.sss), satellites, mode (the sentence's own code: integer for POS and GGA,
letter for RMC/VTG) and fix (none|autonomous|differential|rtk_float|rtk_fixed|estimated).
A bad line gives {{"error": "<reason>", "line": "<the line>"}} and decoding goes on.
OHPR field names: {",".join(FIELD_NAMES)}.
Exit status: 0; 1 if the file cannot be read, or if the output closed early (`| head`)."""


def register(sub: Any) -> None:
    p = sub.add_parser("nmea", help="decode NMEA sentences (MB100 POS, OS5000 OHPR, GGA, …)")
    nsub = p.add_subparsers(dest="nmea_command", metavar="ACTION", required=True)
    d = nsub.add_parser(
        "decode",
        help="print one JSON object per input line",
        description="Decode NMEA 0183 lines into JSON, one object per line.",
        epilog=_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    d.add_argument("file", nargs="?", default="-", help="input file, or - for stdin (default)")
    d.add_argument(
        "--ohpr-fields",
        default="heading,mx,my,mz",
        help="fields the OS5000 was told to send (its X mask), default heading,mx,my,mz",
    )
    d.set_defaults(func=_decode)


def _decode(args: argparse.Namespace) -> int:
    try:
        layout = OhprLayout.from_names(args.ohpr_fields)
    except ValueError as e:
        print(f"altar nmea decode: --ohpr-fields: {e}", file=sys.stderr)
        return 2
    try:
        if args.file == "-":
            _run(sys.stdin.buffer, layout)
        else:
            try:
                f = open(args.file, "rb")  # noqa: SIM115 (closed below; open errors are reads)
            except OSError as e:
                raise _ReadError(e) from None
            with f:
                _run(f, layout)
    except _ReadError as e:
        err = e.args[0]
        print(f"altar nmea decode: cannot read {args.file}: {err.strerror or err}", file=sys.stderr)
        return 1
    return 0


class _ReadError(Exception):
    """An OSError while reading the input; one while writing the output is not one (a closed
    pipe on stdout is `altar`'s to handle, and is no fault of the input file)."""


def _run(stream: IO[bytes], layout: OhprLayout) -> None:
    decoder = NmeaDecoder(layout)
    out = sys.stdout
    read = getattr(stream, "read1", stream.read)
    while True:
        try:
            chunk = read(65536)
        except OSError as e:
            raise _ReadError(e) from None
        events = decoder.feed(chunk) if chunk else decoder.flush()
        for ev in events:
            out.write(json.dumps(_record(ev, layout)) + "\n")
        if events:
            out.flush()
        if not chunk:
            return


def _record(ev: DecoderEvent, layout: OhprLayout) -> dict[str, Any]:
    if isinstance(ev, BadSentence):
        return {"error": ev.reason, "line": _text(ev.line)}
    if isinstance(ev, TextLine):
        return {"error": "not a sentence (no '$')", "line": _text(ev.data)}
    return to_record(ev, layout)


def _text(line: bytes) -> str:
    return line.decode("utf-8", errors="backslashreplace")
