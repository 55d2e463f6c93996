"""A client written from docs/protocol.md alone (struct and sockets, no altar.protocol) drives
`altar robot` (simulated, byte-level devices): Get/Set mode, Add/Get waypoints, a status
subscription, a refusal."""

from __future__ import annotations

import asyncio
import socket
import struct

from altar.runtime.simulated import SimulatedRobot, SimulatedRobotOptions
from altar.sim.scenario import parse_scenario

SC = parse_scenario(
    {
        "origin": {"lat": 57.0147, "lon": 9.986},
        "waypoints": [[0, 0], [10, 0]],
        "controller": "helmsman",
    }
)


def _recv_exact(sock: socket.socket, n: int) -> bytes:
    data = b""
    while len(data) < n:
        chunk = sock.recv(n - len(data))
        assert chunk, "connection closed"
        data += chunk
    return data


def _read_packet(sock: socket.socket) -> bytes:
    """Self-delimiting packets: 0x00 system error (2 B), 0xFF status, else a response."""
    head = _recv_exact(sock, 2)
    if head[0] == 0x00:
        return head
    if head[0] == 0xFF:
        sizes = {0x10: 16, 0x11: 8, 0x04: 2, 0x05: 28, 0x06: 8, 0x12: 12, 0x13: 30, 0x14: 16}
        return head + _recv_exact(sock, sizes[head[1]])
    kind = head[1]
    fixed = {0x01: 1, 0x02: 1, 0x03: 1, 0x04: 2, 0x05: 1, 0x06: 1, 0x07: 1, 0x08: 1}
    if kind in fixed:
        return head + _recv_exact(sock, fixed[kind])
    assert kind == 0x09
    rest = _recv_exact(sock, 10)  # from, to, N u64
    (n,) = struct.unpack("<Q", rest[2:])
    return head + rest + _recv_exact(sock, 16 * n + 1)


def _exchange(sock, request: bytes) -> bytes:
    sock.sendall(request)
    while True:
        pkt = _read_packet(sock)
        if pkt[0] == request[0] and pkt[0] not in (0x00, 0xFF):
            return pkt


def test_a_client_from_the_document_alone():
    async def main():
        robot = SimulatedRobot(SimulatedRobotOptions(SC, time_scale=5.0, listen_port=0))
        await robot.start()
        try:
            port = robot.port

            def client():
                with socket.create_connection(("127.0.0.1", port), timeout=5) as s:
                    # Get operation mode: [header][0x04] → [header][0x04][mode][error]
                    assert _exchange(s, bytes([0x21, 0x04])) == bytes([0x21, 0x04, 0x02, 0x00])
                    # Add waypoint: [h][0x07][lat f64][lon f64] → [h][0x07][error]
                    lat, lon = 57.0147, 9.9862
                    r = _exchange(s, bytes([0x22, 0x07]) + struct.pack("<dd", lat, lon))
                    assert r == bytes([0x22, 0x07, 0x00])
                    # Get waypoints 1..0 (to the end)
                    r = _exchange(s, bytes([0x23, 0x09, 0x01, 0x00]))
                    assert r[:4] == bytes([0x23, 0x09, 1, 1])
                    assert struct.unpack("<Q", r[4:12])[0] == 1
                    assert struct.unpack("<dd", r[12:28]) == (lat, lon)
                    assert r[-1] == 0x00
                    # Set mode 7: out of range (0x03)
                    assert _exchange(s, bytes([0x24, 0x03, 0x07])) == bytes([0x24, 0x03, 0x03])
                    # Subscribe GPS (0x10) every 10 ticks: [h][0x01][sensor][period u16]
                    r = _exchange(s, bytes([0x25, 0x01, 0x10]) + struct.pack("<H", 10))
                    assert r == bytes([0x25, 0x01, 0x00])
                    while True:
                        pkt = _read_packet(s)
                        if pkt[:2] == bytes([0xFF, 0x10]):
                            glat, glon = struct.unpack("<dd", pkt[2:])
                            assert abs(glat - 57.0147) < 1e-5 and abs(glon - 9.986) < 1e-5
                            break

            await asyncio.get_running_loop().run_in_executor(None, client)
        finally:
            await robot.stop()

    asyncio.run(main())
