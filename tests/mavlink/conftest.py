"""A pymavlink ground station over loopback UDP, and a simulated robot with a MAVLink endpoint."""

from __future__ import annotations

import asyncio
import contextlib
import socket
import time
from collections.abc import Callable
from typing import Any

import pytest
from pymavlink.dialects.v20 import common as mav

from altar.mavlink.config import MavlinkConfig, parse_url
from altar.mavlink.protocol_version import register
from altar.mavlink.signing import timestamp_now
from altar.runtime.simulated import SimulatedRobot, SimulatedRobotOptions, default_scenario

register()  # PROTOCOL_VERSION decodes on the ground-station side too

SCALE = 5.0


class Gcs:
    """A ground station: its own socket and pymavlink codec; messages queue as they arrive."""

    def __init__(self, port: int, sysid: int = 255, compid: int = 190, key: bytes | None = None):
        self.addr = ("127.0.0.1", port)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.codec = mav.MAVLink(None, sysid, compid)
        self.codec.robust_parsing = True
        if key is not None:
            self.codec.signing.secret_key = key
            self.codec.signing.sign_outgoing = True
            # ground stations sign with the time (10 µs units since 2015), as the robot does
            self.codec.signing.timestamp = timestamp_now(time.time())
        self.inbox: list[Any] = []
        #: Everything received, never consumed (for counting).
        self.seen: list[Any] = []

    def send(self, msg: Any) -> bytes:
        data = msg.pack(self.codec)
        self.codec.seq = (self.codec.seq + 1) % 256
        self.sock.sendto(data, self.addr)
        return data

    def send_raw(self, data: bytes) -> None:
        self.sock.sendto(data, self.addr)

    def heartbeat(self) -> None:
        self.send(
            mav.MAVLink_heartbeat_message(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3)
        )

    def _drain(self) -> None:
        while True:
            try:
                data = self.sock.recv(65536)
            except BlockingIOError:
                return
            msgs = self.codec.parse_buffer(data) or []
            self.inbox.extend(msgs)
            self.seen.extend(msgs)

    async def wait_for(
        self, kind: str, pred: Callable[[Any], bool] = lambda m: True, timeout: float = 5.0
    ) -> Any:
        """The first queued (or coming) message of that type matching pred; consumed."""
        loop = asyncio.get_running_loop()
        deadline = loop.time() + timeout
        while True:
            self._drain()
            for i, m in enumerate(self.inbox):
                if (not kind or m.get_type() == kind) and pred(m):
                    del self.inbox[: i + 1]
                    return m
            if loop.time() > deadline:
                raise TimeoutError(f"no {kind} within {timeout} s")
            await asyncio.sleep(0.01)

    async def command(self, cmd: int, *params: float, timeout: float = 5.0) -> int:
        p = [*params, *[0.0] * (7 - len(params))]
        self.send(mav.MAVLink_command_long_message(1, 1, cmd, 0, *p))
        ack = await self.wait_for("COMMAND_ACK", lambda m: m.command == cmd, timeout)
        return int(ack.result)

    async def set_mode(self, mode: int) -> int:
        return await self.command(
            mav.MAV_CMD_DO_SET_MODE, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mode
        )

    async def upload(self, items: list[tuple[int, int, float, float]]) -> int:
        """items: (command, frame, lat, lon) for seq 1.. (item 0, home, is added); MISSION_ACK."""
        full = [(mav.MAV_CMD_NAV_WAYPOINT, mav.MAV_FRAME_GLOBAL, 0.0, 0.0), *items]
        self.send(mav.MAVLink_mission_count_message(1, 1, len(full), 0))
        while True:
            msg = await self.wait_for(
                "", lambda m: m.get_type() in ("MISSION_REQUEST_INT", "MISSION_ACK")
            )
            if msg.get_type() == "MISSION_ACK":
                return int(msg.type)
            cmd, frame, lat, lon = full[msg.seq]
            self.send(
                mav.MAVLink_mission_item_int_message(
                    1,
                    1,
                    msg.seq,
                    frame,
                    cmd,
                    0,
                    1,
                    0,
                    0,
                    0,
                    0,
                    round(lat * 1e7),
                    round(lon * 1e7),
                    0,
                    0,
                )
            )

    async def download(self) -> list[tuple[float, float]]:
        self.send(mav.MAVLink_mission_request_list_message(1, 1, 0))
        count = (await self.wait_for("MISSION_COUNT")).count
        out = []
        for seq in range(count):
            self.send(mav.MAVLink_mission_request_int_message(1, 1, seq, 0))
            item = await self.wait_for("MISSION_ITEM_INT", lambda m, s=seq: m.seq == s)
            out.append((item.x * 1e-7, item.y * 1e-7))
        self.send(mav.MAVLink_mission_ack_message(1, 1, 0, 0))
        return out

    def close(self) -> None:
        self.sock.close()


@pytest.fixture
def gcs_class() -> type[Gcs]:
    return Gcs


@contextlib.asynccontextmanager
async def mavlink_robot(**options: Any):
    """A calibrated simulated robot with a MAVLink endpoint on udpin 127.0.0.1 (any port)."""
    mavlink = options.pop("mavlink", None) or MavlinkConfig((parse_url("udpin:127.0.0.1:0"),))
    robot = SimulatedRobot(
        SimulatedRobotOptions(
            options.pop("scenario", None) or default_scenario(),
            time_scale=options.pop("time_scale", SCALE),
            listen_port=0,
            calibrated=options.pop("calibrated", True),
            mavlink=mavlink,
            **options,
        )
    )
    await robot.start()
    try:
        yield robot
    finally:
        await robot.stop()


@pytest.fixture
def robot_with_mavlink():
    return mavlink_robot


def mavlink_port(robot: SimulatedRobot) -> int:
    return int(robot.runtime.mavlink.addresses[0][2])


@pytest.fixture
def port_of():
    return mavlink_port
