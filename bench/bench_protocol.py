"""MCC protocol: codec throughput vs pymavlink, and server status delivery to 50 clients.

1. Codec: encode + decode of one GPS status (18 bytes) per item, against pymavlink encoding and
   parsing GLOBAL_POSITION_INT (MAVLink 2) in the same run; ratio = ours / pymavlink.
2. Server: `altar serve-fake` in its own process; this process runs 50 clients, each subscribed to
   4 sensors at 100 Hz (20,000 statuses/s requested), and measures at the clients the statuses per
   second and the p99 of |arrival interval − 10 ms| per (client, sensor).
"""

from __future__ import annotations

import asyncio
import itertools
import subprocess
import sys
import time

from altar.protocol import GpsStatus, RobotPacketDecoder, Subscribe, encode
from bench.table import print_table, rate, repeat

N_CODEC = 20_000
N_MAVLINK = 5_000
CLIENTS = 50
SENSORS = (0x10, 0x11, 0x06, 0x13)  # GPS, magnetometer, differential, pose
WARMUP_S = 1.0
WINDOW_S = 4.0
REPEATS = 3


def _ours() -> int:
    dec = RobotPacketDecoder()
    for i in range(N_CODEC):
        dec.feed(encode(GpsStatus(57.0147 + i * 1e-9, 9.9860)))
        dec.next_packet()
    return N_CODEC


def _mavlink() -> int:
    from pymavlink.dialects.v20 import common as mavlink2

    enc = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    dec = mavlink2.MAVLink(None)
    for i in range(N_MAVLINK):
        msg = enc.global_position_int_encode(i, 570147000 + i, 99860000, 10000, 1000, 1, 2, 3, 9000)
        dec.parse_buffer(msg.pack(enc))
    return N_MAVLINK


class _Client(asyncio.Protocol):
    def __init__(self, arrivals: dict[int, list[float]]) -> None:
        self.decoder = RobotPacketDecoder()
        self.arrivals = arrivals
        self.transport: asyncio.Transport | None = None

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        assert isinstance(transport, asyncio.Transport)
        self.transport = transport
        transport.write(b"".join(encode(Subscribe(s, s, 1)) for s in SENSORS))

    def data_received(self, data: bytes) -> None:
        now = time.perf_counter()
        self.decoder.feed(data)
        for p in self.decoder:
            sensor = getattr(p, "SENSOR", None)
            if sensor is not None:
                self.arrivals[sensor].append(now)


async def _fan_out(port: int) -> tuple[float, float]:
    loop = asyncio.get_running_loop()
    logs = [{s: [] for s in SENSORS} for _ in range(CLIENTS)]
    transports = []
    for log in logs:
        t, _ = await loop.create_connection(lambda log=log: _Client(log), "127.0.0.1", port)
        transports.append(t)
    await asyncio.sleep(WARMUP_S)
    t0 = time.perf_counter()
    await asyncio.sleep(WINDOW_S)
    t1 = time.perf_counter()
    for t in transports:
        t.close()
    count = 0
    jitter: list[float] = []
    for log in logs:
        for times in log.values():
            window = [x for x in times if t0 <= x < t1]
            count += len(window)
            jitter.extend(abs(b - a - 0.010) for a, b in itertools.pairwise(window))
    jitter.sort()
    p99 = jitter[int(0.99 * (len(jitter) - 1))] if jitter else float("nan")
    return count / (t1 - t0), p99 * 1e3


def _server() -> tuple[subprocess.Popen[str], int]:
    code = "import sys; from altar.cli import main; sys.exit(main(sys.argv[1:]))"
    proc = subprocess.Popen(
        [sys.executable, "-c", code, "serve-fake", "--listen", "127.0.0.1:0"],
        stdout=subprocess.PIPE,
        text=True,
    )
    assert proc.stdout is not None
    line = proc.stdout.readline()
    return proc, int(line.rsplit(":", 1)[1])


def main() -> None:
    ours = rate(_ours, 5)
    mav = rate(_mavlink, 5)
    print_table(
        "Protocol codec: encode + decode per second (GPS status vs MAVLink GLOBAL_POSITION_INT)",
        ["codec", "min /s", "median /s", "max /s"],
        [
            ["altar.protocol GPS status (18 B)", *ours],
            ["pymavlink GLOBAL_POSITION_INT (v2)", *mav],
            ["ratio (median; goal >= 1)", "", ours[1] / mav[1], ""],
        ],
    )
    print()
    proc, port = _server()
    try:
        results = [asyncio.run(_fan_out(port)) for _ in range(REPEATS)]
    finally:
        proc.terminate()
        proc.wait(5)
    rates = [r[0] for r in results]
    p99s = [r[1] for r in results]
    print_table(
        f"MCC server: {CLIENTS} clients x {len(SENSORS)} sensors x 100 Hz, measured in a client "
        f"process over {WINDOW_S:g} s, {REPEATS} runs",
        ["figure", "min", "median", "max", "goal"],
        [
            ["statuses/s (requested 20000)", *repeat(iter(rates).__next__, REPEATS), "20000"],
            ["p99 |period - 10 ms| (ms)", *repeat(iter(p99s).__next__, REPEATS), "<= 5"],
        ],
    )


if __name__ == "__main__":
    main()
