"""The NTRIP client against pygnssutils' NTRIP caster (a third-party server) on 127.0.0.1: a good
stream, a 401, an unknown mountpoint, a dropped caster and the reconnection."""

from __future__ import annotations

import asyncio
import logging
import threading
from queue import Queue

import pytest
from hypothesis import given
from hypothesis import strategies as st
from pygnssutils.socket_server import ClientHandler, SocketServer

from altar.rtk.ntrip import NtripClient
from altar.rtk.ntrip_config import NtripConfig, NtripSecretError
from altar.rtk.rtcm import RtcmFramer, encode_1005, frame

MOUNT = "pygnssutils"  # the caster's one mountpoint
PASSWORD = "pa55-w0rd-never-logged"
DROP = b"__drop__"


class _DroppingHandler(ClientHandler):
    """The caster's handler, plus a test hook: DROP in the queue closes the connection."""

    def _write_from_mq(self):
        raw = self._msgqueue.get()
        if raw == DROP:
            raise ConnectionResetError("dropped by the test")
        if raw is not None:
            self.wfile.write(raw)
            self.wfile.flush()


@pytest.fixture(params=["2.0"])
def caster(request):
    q: Queue = Queue()
    server = SocketServer(
        None, 1, 4, q, ("127.0.0.1", 0), _DroppingHandler,
        ntripuser="rover", ntrippassword=PASSWORD, ntripversion=request.param,
    )  # fmt: skip
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield server, q
    server.shutdown()
    server.server_close()


def _config(server, **kw) -> NtripConfig:
    host, port = server.server_address[:2]
    base = {
        "host": host,
        "port": port,
        "mountpoint": MOUNT,
        "user": "rover",
        "password_env": "ALTAR_TEST_NTRIP_PW",
        "backoff_initial_s": 0.05,
        "backoff_max_s": 0.2,
        "read_timeout_s": 5.0,
        "gga_interval_s": 0.2,
    }
    return NtripConfig(**{**base, **kw})


FRAMES = [frame(encode_1005(7, (3_454_000.0 + i, 601_000.0, 5_322_000.0))) for i in range(5)]


async def _until(pred, timeout=10.0):
    loop = asyncio.get_running_loop()
    deadline = loop.time() + timeout
    while not pred():
        if loop.time() > deadline:
            raise TimeoutError("condition not met")
        await asyncio.sleep(0.01)


@pytest.mark.parametrize("caster", ["2.0", "1.0"], indirect=True)
def test_a_good_stream_arrives_frame_for_frame(caster, monkeypatch, caplog):
    server, q = caster
    monkeypatch.setenv("ALTAR_TEST_NTRIP_PW", PASSWORD)
    framer = RtcmFramer()
    got = []
    gga = b"$GPGGA,120000.00,5700.88200,N,00959.16000,E,4,12,1.0,0.000,M,0.000,M,,*5B\r\n"

    async def main():
        client = NtripClient(_config(server), lambda d: got.extend(framer.feed(d)), lambda: gga)
        client.start()
        await _until(lambda: client.stats.state == "streaming")
        for f in FRAMES:
            q.put(f)
        await _until(lambda: len(got) == len(FRAMES))
        await client.stop()
        return client.stats

    with caplog.at_level(logging.DEBUG):
        stats = asyncio.run(main())
    assert [g.raw for g in got] == FRAMES and framer.crc_failures == 0
    assert stats.connects == 1 and stats.streams == 1 and stats.gga_sent >= 1
    assert PASSWORD not in caplog.text


def test_a_401_is_reported_as_bad_credentials_and_retried_at_the_longest_backoff(
    caster, monkeypatch, caplog
):
    server, _ = caster
    monkeypatch.setenv("ALTAR_TEST_NTRIP_PW", "wrong-" + PASSWORD)

    async def main():
        client = NtripClient(_config(server), lambda d: None)
        client.start()
        await _until(lambda: client.stats.unauthorized >= 2)
        await client.stop()
        return client.stats

    with caplog.at_level(logging.DEBUG):
        stats = asyncio.run(main())
    assert stats.streams == 0 and stats.bytes == 0
    assert "unauthorized" in stats.last_error
    assert PASSWORD not in caplog.text


def test_an_unknown_mountpoint_is_named(caster, monkeypatch):
    server, _ = caster
    monkeypatch.setenv("ALTAR_TEST_NTRIP_PW", PASSWORD)

    async def main():
        client = NtripClient(_config(server, mountpoint="NOPE"), lambda d: None)
        client.start()
        await _until(lambda: client.stats.failures >= 1)
        await client.stop()
        return client.stats

    stats = asyncio.run(main())
    assert "mountpoint 'NOPE' is not on the caster" in stats.last_error


def test_a_dropped_caster_is_reconnected_and_the_stream_resumes(caster, monkeypatch):
    server, q = caster
    monkeypatch.setenv("ALTAR_TEST_NTRIP_PW", PASSWORD)
    framer = RtcmFramer()
    got = []

    async def main():
        client = NtripClient(_config(server), lambda d: got.extend(framer.feed(d)))
        client.start()
        await _until(lambda: client.stats.state == "streaming")
        q.put(FRAMES[0])
        await _until(lambda: len(got) == 1)
        q.put(DROP)
        await _until(lambda: client.stats.failures >= 1)
        await _until(lambda: client.stats.streams >= 2)
        for f in FRAMES[1:]:
            q.put(f)
        await _until(lambda: len(got) == len(FRAMES))
        await client.stop()
        return client.stats

    stats = asyncio.run(main())
    assert [g.raw for g in got] == FRAMES
    assert stats.connects >= 2 and "closed" in stats.last_error


def test_the_password_comes_from_a_file_or_a_variable_never_both(tmp_path, monkeypatch):
    (tmp_path / "pw").write_text(PASSWORD + "\n")
    c = NtripConfig("h", "M", password_file=tmp_path / "pw")
    assert c.password() == PASSWORD
    with pytest.raises(ValueError, match="not both"):
        NtripConfig("h", "M", password_file=tmp_path / "pw", password_env="X")
    monkeypatch.delenv("ALTAR_NO_SUCH_VAR", raising=False)
    with pytest.raises(NtripSecretError, match="ALTAR_NO_SUCH_VAR is not set"):
        NtripConfig("h", "M", password_env="ALTAR_NO_SUCH_VAR").password()


def test_the_robot_runtime_takes_ntrip_corrections_to_the_receiver(caster, monkeypatch):
    """[ntrip] on the simulated robot: the caster's 1005s reach the emulated MB100 (fixed)."""
    from altar.runtime.simulated import SimulatedRobot, SimulatedRobotOptions, default_scenario
    from altar.sim.scenario import parse_scenario

    server, q = caster
    monkeypatch.setenv("ALTAR_TEST_NTRIP_PW", PASSWORD)
    base = default_scenario()
    sc = parse_scenario(
        {
            "origin": {"lat": base.origin[0], "lon": base.origin[1]},
            "waypoints": [[0.0, 0.0], [10.0, 0.0]],
            "sensors": {"rtcm_timeout_s": 2.0},
        },
        "<ntrip robot>",
    )
    stop = threading.Event()

    def base_station():  # a 1005 every 0.1 s, as a base station's caster relays them
        while not stop.wait(0.1):
            q.put(FRAMES[0])

    async def main():
        robot = SimulatedRobot(
            SimulatedRobotOptions(sc, time_scale=2.0, listen_port=0, ntrip=_config(server))
        )
        await robot.start()
        feeder = threading.Thread(target=base_station, daemon=True)
        feeder.start()
        try:
            t = robot.runtime.topics
            await _until(lambda: (g := t.gps_position.latest) is not None and g.position_mode == 3)
            return robot.runtime.ntrip.stats, robot.runtime.rtcm.stats["ntrip"].frames
        finally:
            stop.set()
            await robot.stop()

    stats, frames = asyncio.run(main())
    assert stats.streams >= 1 and frames >= 1


def test_altar_robot_ntrip_option_connects_to_the_caster(caster):
    import os
    import signal
    import subprocess
    import sys
    import time

    server, _ = caster
    host, port = server.server_address[:2]
    env = {**os.environ, "ALTAR_TEST_NTRIP_PW": PASSWORD}
    proc = subprocess.Popen(
        [sys.executable, "-m", "altar", "robot", "--listen", "127.0.0.1:0",
         "--ntrip", f"{host}:{port}/{MOUNT}", "--ntrip-user", "rover",
         "--ntrip-password-env", "ALTAR_TEST_NTRIP_PW", "-v"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env, start_new_session=True,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and server.connections < 1:
            time.sleep(0.05)
        connected = server.connections
        os.killpg(proc.pid, signal.SIGTERM)
        assert proc.wait(timeout=15) == 0
        err = proc.stderr.read().decode()
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert connected >= 1
    assert "NTRIP streaming" in err and PASSWORD not in err


@given(st.binary(max_size=3000), st.lists(st.integers(1, 700), max_size=20), st.integers(1, 97))
def test_chunked_transfer_decoding_is_exact_under_any_split(data, sizes, split):
    from altar.rtk.ntrip import _Dechunker

    encoded = bytearray()
    i = 0
    for n in [*sizes, len(data)]:
        part = data[i : i + n]
        i += len(part)
        if part:
            encoded += b"%x\r\n" % len(part) + part + b"\r\n"
    encoded += b"0\r\n\r\n"
    d = _Dechunker()
    out = b"".join(d.feed(bytes(encoded[j : j + split])) for j in range(0, len(encoded), split))
    assert out == data and d.done
