"""`altar netcalc`: worksheet 7.2's network figures from the codec, beside a loopback run."""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import socket
import ssl
import statistics
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from altar.cli.argtypes import float_in
from altar.client import MccClient
from altar.fake_robot import FakeRobot
from altar.protocol import CommandType
from altar.protocol.codec import request_size, response_size
from altar.protocol.netcalc import (
    DRIVE_RATE_HZ,
    RATES_HZ,
    STATUS_CASES,
    TCP_IPV6_HEADER_BYTES,
    TLS13_RECORD_OVERHEAD_BYTES,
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
        "bytes per write (one TCP segment each with TCP_NODELAY), scaled per second. The TLS "
        "columns repeat the same subscription sets and window against a second server "
        "with mutual TLS (throw-away keys), counting the bytes actually sent on the wire "
        "(records included) through a counting relay.",
    )
    p.add_argument(
        "--seconds",
        type=float_in(0.5, 10.0, "seconds"),
        default=4.0,
        help="measurement window, 0.5 to 10 s (default 4)",
    )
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


def _ratio(a: float, b: float) -> str:
    return f"{a / b:.2f}×" if b > 0 else "-"  # a short window may hold no 1 Hz status


def _time_text(seconds: float) -> str:
    if seconds >= 1e-3:
        return f"{seconds * 1e3:.2f} ms"
    return f"{seconds * 1e6:.2f} μs"


def _run(args: argparse.Namespace) -> int:
    measured, tls = asyncio.run(_measure_both(args.seconds))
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
                    status_rate_kbitps(
                        sizes, f, coalesced=True, record_bytes=TLS13_RECORD_OVERHEAD_BYTES
                    ),
                    tls[(case, f)],
                    _ratio(tls[(case, f)], measured[(case, f)]),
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
            "computed, coalesced, TLS",
            "measured, TLS",
            "TLS ÷ plain",
        ],
        rows,
    )
    print(
        f"TLS ({tls['version']}, {tls['cipher']}): {tls['record_overhead']:.1f} bytes per record "
        f"on top of the application bytes (computed column: {TLS13_RECORD_OVERHEAD_BYTES}); "
        f"the mutual-TLS handshake costs {tls['handshake_up']:.0f} bytes to the robot and "
        f"{tls['handshake_down']:.0f} from it (session tickets included), once per connection, "
        f"{tls['handshake_s'] * 1e3:.1f} ms on loopback.\n"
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
        f"Table 7.17 divides bytes by kbit/s, a factor 8 short: {wp_bytes} bytes at 56 kbit/s "
        f"take {transfer_time_s(wp_bytes, 56.0) * 1e3:.1f} ms, not "
        f"{wp_bytes / 56.0:.2f} ms. Both are shown. Measured on "
        f"loopback: {measured['add_bytes']:.0f} application bytes per exchange, round trip "
        f"{measured['add_rtt_s'] * 1e6:.0f} μs (median); over TLS {tls['add_bytes']:.0f} bytes "
        f"on the wire, round trip {tls['add_rtt_s'] * 1e6:.0f} μs.\n"
    )

    drive_bytes = exchange_bytes(CommandType.SET_DIFFERENTIAL)
    _table(
        "7.2.3: driving externally (Set differential at 10 Hz)",
        ["figure", "worksheet", "computed", "measured (loopback)", "measured, TLS"],
        [
            [
                "bytes per command + response",
                WORKSHEET_7_2_3_BYTES,
                drive_bytes,
                f"{measured['drive_bytes']:.0f} + 2×{hdr}",
                f"{tls['drive_bytes']:.0f} + 2×{hdr}",
            ],
            [
                "kbit/s",
                WORKSHEET_7_2_3_KBITPS,
                drive_rate_kbitps(DRIVE_RATE_HZ),
                measured["drive_kbitps"],
                tls["drive_kbitps"],
            ],
        ],
    )
    print(
        "Measured = 8·(bytes written + 60·writes) per second over "
        f"{args.seconds:g} s; a coalesced tick is one write, so the measurement follows the "
        "coalesced column. TLS: 8·(bytes on the wire + 60·writes) per second, a write being "
        "one TLS record and one segment."
    )
    return 0


@dataclass(slots=True)
class _Pipe:
    up: int = 0  # bytes on the wire, MCC → robot
    down: int = 0  # robot → MCC


class _CountingRelay:
    """Loopback TCP relay to a server port that counts the bytes it forwards (TLS records and
    handshakes included: what the link would carry), one `_Pipe` per connection in order."""

    def __init__(self, target_port: int) -> None:
        self.target_port = target_port
        self.pipes: list[_Pipe] = []
        self.port = 0
        self._server: asyncio.Server | None = None
        self._writers: list[asyncio.StreamWriter] = []

    async def __aenter__(self) -> _CountingRelay:
        self._server = await asyncio.start_server(self._serve, "127.0.0.1", 0)
        self.port = self._server.sockets[0].getsockname()[1]
        return self

    async def __aexit__(self, *exc: object) -> None:
        assert self._server is not None
        self._server.close()
        for w in self._writers:
            w.close()  # the pumps see the end of their streams and return
        await asyncio.sleep(0)

    async def _serve(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        pipe = _Pipe()
        self.pipes.append(pipe)
        up_reader, up_writer = await asyncio.open_connection("127.0.0.1", self.target_port)
        self._writers += [writer, up_writer]
        for w in (writer, up_writer):
            with contextlib.suppress(OSError):
                w.get_extra_info("socket").setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)

        async def pump(src: asyncio.StreamReader, dst: asyncio.StreamWriter, up: bool) -> None:
            with contextlib.suppress(OSError, ConnectionError):
                while data := await src.read(65536):
                    if up:
                        pipe.up += len(data)
                    else:
                        pipe.down += len(data)
                    dst.write(data)
                    await dst.drain()
            dst.close()

        await asyncio.gather(pump(reader, up_writer, True), pump(up_reader, writer, False))


async def _measure_both(window_s: float) -> tuple[dict[Any, float], dict[Any, Any]]:
    """The plain measurement, then the same over mutual TLS (throw-away keys)."""
    from altar.tls import init_keys

    with tempfile.TemporaryDirectory(prefix="altar-netcalc-") as tmp:
        keys = Path(tmp) / "keys"
        init_keys(keys)
        # One after the other: side by side, the two servers' ticks would delay each other.
        plain = await _measure(window_s)
        tls = await _measure(window_s, keys)
    return plain, tls


async def _measure(window_s: float, tls_dir: Path | None = None) -> dict[Any, Any]:
    robot = FakeRobot()
    out: dict[Any, Any] = {}
    server_ctx: ssl.SSLContext | None = None
    client_ctx: ssl.SSLContext | None = None
    if tls_dir is not None:
        from altar.tls import client_context, server_context

        server_ctx, client_ctx = server_context(tls_dir), client_context(tls_dir)
    async with (
        MccServer(robot, "127.0.0.1", 0, ssl=server_ctx) as server,
        _CountingRelay(server.port) as relay,
    ):
        # Over TLS every client goes through the relay, which sees the bytes on the wire.
        port = server.port if tls_dir is None else relay.port

        async def connect(to: int = port) -> MccClient:
            return await MccClient.connect("127.0.0.1", to, keepalive_s=None, ssl=client_ctx)

        clients: dict[tuple[str, float], MccClient] = {}
        for case, sensors in STATUS_CASES.items():
            for f in RATES_HZ:
                c = await connect()
                for s in sensors:
                    await c.subscribe(s, hz=f)
                clients[(case, f)] = c
        rtts = []
        if tls_dir is not None:
            # Round trips straight to the server (the relay would add its own hop).
            t0 = time.perf_counter()
            direct = await connect(server.port)
            out["handshake_s"] = time.perf_counter() - t0
            ssl_object = direct._writer.get_extra_info("ssl_object")
            out["version"], out["cipher"] = ssl_object.version(), ssl_object.cipher()[0]
            for i in range(50):
                t0 = time.perf_counter()
                await direct.add_waypoint(57.0147 + i * 1e-5, 9.9860)
                rtts.append(time.perf_counter() - t0)
            await direct.clear_waypoints()
            await direct.close()
            while server.client_count > len(clients):  # its connection_lost has run
                await asyncio.sleep(0.01)
        commander = await connect()
        while server.client_count <= len(clients):  # TLS 1.3: the client may finish first
            await asyncio.sleep(0.001)
        stats = server.connection_stats()  # live counters, in connection order
        conns = {key: stats[i] for i, key in enumerate(clients)}
        cmd = stats[len(clients)]
        pipes = {key: relay.pipes[i] for i, key in enumerate(clients)} if tls_dir else {}
        cmd_pipe = relay.pipes[len(clients)] if tls_dir else _Pipe()
        if tls_dir is not None:
            await asyncio.sleep(0.05)  # the server's session tickets arrive after the handshake
            out["handshake_up"], out["handshake_down"] = cmd_pipe.up, cmd_pipe.down

        # Adding waypoints: bytes and round trip (nothing else goes over this connection).
        for i in range(50):
            before = cmd.bytes_in + cmd.bytes_out
            wire = cmd_pipe.up + cmd_pipe.down
            t0 = time.perf_counter()
            await commander.add_waypoint(57.0147 + i * 1e-5, 9.9860)
            if tls_dir is None:
                rtts.append(time.perf_counter() - t0)
                out["add_bytes"] = cmd.bytes_in + cmd.bytes_out - before
            else:
                out["add_bytes"] = cmd_pipe.up + cmd_pipe.down - wire
        await commander.clear_waypoints()
        out["add_rtt_s"] = statistics.median(rtts)

        await asyncio.sleep(0.3)  # every subscription past its first status
        snap = {k: (c.bytes_out, c.writes) for k, c in conns.items()}
        wire0 = {k: p.down for k, p in pipes.items()}
        d0 = (cmd.bytes_in, cmd.bytes_out, cmd.writes)
        cmd_wire0 = (cmd_pipe.up, cmd_pipe.down)
        t_start = time.monotonic()
        n_drive = 0
        while (elapsed := time.monotonic() - t_start) < window_s:
            await commander.drive(0.5, 0.0)
            n_drive += 1
            await asyncio.sleep(max(0.0, n_drive / DRIVE_RATE_HZ - elapsed))
        dt = time.monotonic() - t_start
        app = wire = records = 0
        for k, conn in conns.items():
            b0, w0 = snap[k]
            b, w = conn.bytes_out - b0, conn.writes - w0
            if tls_dir is not None:
                app, records = app + b, records + w
                b = pipes[k].down - wire0[k]  # what went over the link
                wire += b
            out[k] = 8.0 * (b + TCP_IPV6_HEADER_BYTES * w) / dt / 1000.0
        out["record_overhead"] = (wire - app) / max(records, 1)
        b_in = cmd.bytes_in - d0[0]
        b_out = cmd.bytes_out - d0[1]
        writes = cmd.writes - d0[2]
        if tls_dir is not None:
            b_in, b_out = cmd_pipe.up - cmd_wire0[0], cmd_pipe.down - cmd_wire0[1]
        out["drive_bytes"] = (b_in + b_out) / max(n_drive, 1)
        # One segment per request (the client writes each at once) and per response write.
        segments = n_drive + writes
        out["drive_kbitps"] = 8.0 * (b_in + b_out + TCP_IPV6_HEADER_BYTES * segments) / dt / 1e3
        await commander.abort()
        for c in [*clients.values(), commander]:
            await c.close()
    return out
