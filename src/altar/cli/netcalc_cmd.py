"""`altar netcalc`: worksheet 7.2's network figures from the codec, beside a loopback run."""

from __future__ import annotations

import argparse
import asyncio
import statistics
import time
from collections.abc import Sequence
from typing import Any

from altar.client import MccClient
from altar.fake_robot import FakeRobot
from altar.protocol import CommandType
from altar.protocol.codec import request_size, response_size
from altar.protocol.netcalc import (
    DRIVE_RATE_HZ,
    RATES_HZ,
    STATUS_CASES,
    TCP_IPV6_HEADER_BYTES,
    TYPICAL_KBITPS,
    WORKSHEET_7_2_3_BYTES,
    WORKSHEET_7_2_3_KBITPS,
    WORKSHEET_7_16_KBITPS,
    WORKSHEET_7_17_BYTES,
    WORKSHEET_7_17_TEXT,
    case_status_bytes,
    drive_rate_kbitps,
    exchange_bytes,
    status_rate_kbitps,
    transfer_time_s,
    worksheet_transfer_time_s,
)
from altar.server import MccServer


def register(sub: Any) -> None:
    p = sub.add_parser(
        "netcalc",
        help="worksheet 7.2's network load, computed from the codec and measured on loopback",
        description="Prints tables 7.16, 7.17 and the 7.2.3 figure computed from the codec's "
        "packet sizes (60-byte TCP+IPv6 header per packet, as the worksheets count), beside the "
        "worksheets' own values; then with statuses coalesced per 10 ms tick (one header per "
        "tick, as the server sends them); then a measured column: application bytes the server "
        "actually wrote over loopback during a few seconds of each subscription set, plus 60 "
        "bytes per write (one TCP segment each with TCP_NODELAY), scaled per second.",
    )
    p.add_argument("--seconds", type=float, default=4.0, help="measurement window (default 4)")
    p.set_defaults(func=_run)


def _table(title: str, header: Sequence[str], rows: Sequence[Sequence[object]]) -> None:
    cells = [list(header)] + [[_fmt(c) for c in row] for row in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(header))]
    print(f"## {title}")
    for n, row in enumerate(cells):
        padded = [c.rjust(w) if n else c.ljust(w) for c, w in zip(row, widths, strict=True)]
        print("| " + " | ".join(padded) + " |")
        if n == 0:
            print("|" + "|".join("-" * (w + 2) for w in widths) + "|")
    print()


def _fmt(v: object) -> str:
    if isinstance(v, float):
        return f"{v:.3f}" if abs(v) < 1000 else f"{v:.1f}"
    return str(v)


def _time_text(seconds: float) -> str:
    if seconds >= 1e-3:
        return f"{seconds * 1e3:.2f} ms"
    return f"{seconds * 1e6:.2f} μs"


def _run(args: argparse.Namespace) -> int:
    if not 0.5 <= args.seconds <= 10.0:
        print("altar netcalc: --seconds must be within 0.5..10", flush=True)
        return 2
    measured = asyncio.run(_measure(args.seconds))
    hdr = TCP_IPV6_HEADER_BYTES

    rows = []
    for case in STATUS_CASES:
        sizes = case_status_bytes(case)
        for i, f in enumerate(RATES_HZ):
            rows.append(
                [
                    case,
                    f"{f:g}",
                    "+".join(str(s) for s in sizes),
                    WORKSHEET_7_16_KBITPS[case][i],
                    status_rate_kbitps(sizes, f),
                    status_rate_kbitps(sizes, f, coalesced=True),
                    measured[(case, f)],
                ]
            )
    _table(
        "Table 7.16: periodic statuses, kbit/s",
        [
            "case",
            "Hz",
            "status bytes (codec)",
            "worksheet",
            "computed, 1 header/packet",
            "computed, coalesced",
            "measured (loopback)",
        ],
        rows,
    )

    wp_bytes = exchange_bytes(CommandType.ADD_WAYPOINT)
    rows = []
    for tech, kbit in TYPICAL_KBITPS.items():
        rows.append(
            [
                tech,
                f"{kbit:g}",
                WORKSHEET_7_17_TEXT[tech],
                _time_text(worksheet_transfer_time_s(wp_bytes, kbit)),
                _time_text(transfer_time_s(wp_bytes, kbit)),
            ]
        )
    _table(
        f"Table 7.17: adding a waypoint, {request_size(CommandType.ADD_WAYPOINT)} + "
        f"{response_size(CommandType.ADD_WAYPOINT)} + 2×{hdr} = {wp_bytes} bytes "
        f"(worksheet: {WORKSHEET_7_17_BYTES})",
        [
            "technology",
            "kbit/s",
            "worksheet",
            "bytes ÷ kbit/s (worksheet's arithmetic)",
            "8·bytes ÷ bit/s (correct)",
        ],
        rows,
    )
    print(
        "Table 7.17 divides bytes by kbit/s, a factor 8 short: 141 bytes at 56 kbit/s take "
        f"{transfer_time_s(wp_bytes, 56.0) * 1e3:.1f} ms, not 2.52 ms. Both are shown. Measured on "
        f"loopback: {measured['add_bytes']:.0f} application bytes per exchange, round trip "
        f"{measured['add_rtt_s'] * 1e6:.0f} μs (median).\n"
    )

    drive_bytes = exchange_bytes(CommandType.SET_DIFFERENTIAL)
    _table(
        "7.2.3: driving externally (Set differential at 10 Hz)",
        ["figure", "worksheet", "computed", "measured (loopback)"],
        [
            [
                "bytes per command + response",
                WORKSHEET_7_2_3_BYTES,
                drive_bytes,
                f"{measured['drive_bytes']:.0f} + 2×{hdr}",
            ],
            [
                "kbit/s",
                WORKSHEET_7_2_3_KBITPS,
                drive_rate_kbitps(DRIVE_RATE_HZ),
                measured["drive_kbitps"],
            ],
        ],
    )
    print(
        "Measured = 8·(bytes written + 60·writes) per second over "
        f"{args.seconds:g} s; a coalesced tick is one write, so the measurement follows the "
        "coalesced column."
    )
    return 0


async def _measure(window_s: float) -> dict[Any, float]:
    robot = FakeRobot()
    out: dict[Any, float] = {}
    async with MccServer(robot, "127.0.0.1", 0) as server:
        clients: dict[tuple[str, float], MccClient] = {}
        for case, sensors in STATUS_CASES.items():
            for f in RATES_HZ:
                c = await MccClient.connect("127.0.0.1", server.port, keepalive_s=None)
                for s in sensors:
                    await c.subscribe(s, hz=f)
                clients[(case, f)] = c
        commander = await MccClient.connect("127.0.0.1", server.port, keepalive_s=None)
        stats = server.connection_stats()  # live counters, in connection order
        conns = {key: stats[i] for i, key in enumerate(clients)}
        cmd = stats[len(clients)]

        # Adding waypoints: bytes and round trip (nothing else goes over this connection).
        rtts = []
        for i in range(50):
            before = cmd.bytes_in + cmd.bytes_out
            t0 = time.perf_counter()
            await commander.add_waypoint(57.0147 + i * 1e-5, 9.9860)
            rtts.append(time.perf_counter() - t0)
            out["add_bytes"] = cmd.bytes_in + cmd.bytes_out - before
        await commander.clear_waypoints()
        out["add_rtt_s"] = statistics.median(rtts)

        await asyncio.sleep(0.3)  # every subscription past its first status
        snap = {k: (c.bytes_out, c.writes) for k, c in conns.items()}
        d0 = (cmd.bytes_in, cmd.bytes_out, cmd.writes)
        t_start = time.monotonic()
        n_drive = 0
        while (elapsed := time.monotonic() - t_start) < window_s:
            await commander.drive(0.5, 0.0)
            n_drive += 1
            await asyncio.sleep(max(0.0, n_drive / DRIVE_RATE_HZ - elapsed))
        dt = time.monotonic() - t_start
        for k, conn in conns.items():
            b0, w0 = snap[k]
            b, w = conn.bytes_out - b0, conn.writes - w0
            out[k] = 8.0 * (b + TCP_IPV6_HEADER_BYTES * w) / dt / 1000.0
        b_in = cmd.bytes_in - d0[0]
        b_out = cmd.bytes_out - d0[1]
        writes = cmd.writes - d0[2]
        out["drive_bytes"] = (b_in + b_out) / max(n_drive, 1)
        # One segment per request (the client writes each at once) and per response write.
        segments = n_drive + writes
        out["drive_kbitps"] = 8.0 * (b_in + b_out + TCP_IPV6_HEADER_BYTES * segments) / dt / 1e3
        await commander.abort()
        for c in [*clients.values(), commander]:
            await c.close()
    return out
