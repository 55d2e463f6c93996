"""robuBOX PURE codec: telegrams encoded + decoded per second, against bare `struct`.

Each item is one encode and one decode through the public decoders (`decode_server` for what a
base sends, `decode_client` for what a driver sends), with validation. The baseline packs and
unpacks the same Differential-status layout with a precompiled `struct.Struct`, nothing else;
ratio = ours / baseline. The driver needs about 45 telegrams/s (3 statuses at 20, 20 and 0.5 Hz
plus 20 commands/s), so the figure that matters is the headroom.
"""

from __future__ import annotations

import struct

from altar.pure import (
    DifferentialCommand,
    DifferentialStatus,
    DirectoryEntry,
    DirectoryReply,
    LocalizationStatus,
    decode_client,
    decode_server,
)
from bench.table import print_table, rate

N = 20_000
REPEATS = 5
_RAW = struct.Struct("<BHQ4f")


def _baseline() -> int:
    for i in range(N):
        _RAW.unpack(_RAW.pack(0xFF, 6, i, 0.5, 0.48, 0.2, 0.19))
    return N


def _server(make: object) -> object:
    def run() -> int:
        for i in range(N):
            decode_server(make(i).encode())  # type: ignore[operator]
        return N

    return run


def _command() -> int:
    for i in range(N):
        decode_client(DifferentialCommand(i * 1e-5, 0.2).encode())
    return N


def main() -> None:
    directory = DirectoryReply(tuple(DirectoryEntry(0x4000 + s, s) for s in range(7)))
    cases = [
        ("bare struct (baseline)", _baseline),
        ("DifferentialStatus 27 B", _server(lambda i: DifferentialStatus(i, 0.5, 0.48, 0.2, 0.19))),
        ("LocalizationStatus 39 B", _server(lambda i: LocalizationStatus(i, 1.5, -2.25, 0.7, 16))),
        ("DirectoryReply 33 B", _server(lambda i: directory)),
        ("DifferentialCommand 11 B", _command),
    ]
    rows = []
    base_median = 0.0
    for name, fn in cases:
        lo, med, hi = rate(fn, REPEATS)  # type: ignore[arg-type]
        if not base_median:
            base_median = med
        rows.append((name, lo, med, hi, med / base_median))
    print_table(
        f"robuBOX PURE codec: encode + decode per second ({N} items x {REPEATS} repeats)",
        ("telegram", "min /s", "median /s", "max /s", "ratio to struct"),
        rows,
    )


if __name__ == "__main__":
    main()
