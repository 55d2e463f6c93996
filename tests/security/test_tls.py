"""Mutual TLS on the MCC link over 127.0.0.1: who gets through the handshake, who can read or
command, the allowlist, the key folder (no overwrite, 0600 keys) and the listening policy."""

from __future__ import annotations

import asyncio
import contextlib
import ssl
import stat
import threading
import time
from collections.abc import Awaitable, Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
from cryptography import x509
from cryptography.x509.oid import NameOID

from altar import tls
from altar.cli import main
from altar.client import ConnectionLost, MccClient
from altar.fake_robot import FakeRobot
from altar.protocol import (
    AddWaypoint,
    ClearWaypoints,
    GetMode,
    Mode,
    SensorId,
    SetDifferential,
    SetMode,
    Subscribe,
    encode,
)
from altar.server import MccServer

LAT0, LON0 = 57.0147, 9.9860
ROUTE = [(LAT0, LON0), (LAT0 + 1e-4, LON0), (LAT0 + 2e-4, LON0 + 1e-4)]


@dataclass(frozen=True)
class Keys:
    good: Path  # the robot's folder: CA, robot, clients mcc and laptop
    other: Path  # an unrelated CA with the same names


@pytest.fixture(scope="module")
def keys(tmp_path_factory: pytest.TempPathFactory) -> Keys:
    good = tmp_path_factory.mktemp("keys") / "robot-keys"
    other = tmp_path_factory.mktemp("other") / "evil-keys"
    tls.init_keys(good)
    tls.add_mcc(good, "laptop")
    tls.init_keys(other)
    return Keys(good, other)


def _snapshot(robot: FakeRobot) -> tuple[Any, ...]:
    s = robot.state
    return (robot.mode(), tuple(robot.waypoints()), s.x_m, s.y_m, s.heading_rad)


def run_tls(
    keys: Keys,
    test: Callable[[MccServer, FakeRobot], Awaitable[None]],
    allowed: frozenset[str] | None = None,
) -> None:
    """A TLS server in front of a FakeRobot that already holds ROUTE (no client holds control)."""

    async def main_() -> None:
        robot = FakeRobot()
        for lat, lon in ROUTE:
            assert robot.add_waypoint(lat, lon).accepted
        server = MccServer(robot, "127.0.0.1", 0, ssl=tls.server_context(keys.good, allowed))
        async with server:
            await asyncio.wait_for(test(server, robot), 20.0)

    asyncio.run(main_())


def _attacker_context(cert_dir: Path | None, *, verify: Path | None) -> ssl.SSLContext:
    """A TLS client that presents `cert_dir`'s mcc certificate (or none), verifying the robot
    against `verify`'s CA (or not at all)."""
    ctx = ssl.SSLContext(ssl.PROTOCOL_TLS_CLIENT)
    if verify is None:
        ctx.check_hostname = False
        ctx.verify_mode = ssl.CERT_NONE
    else:
        ctx.load_verify_locations(cafile=verify / tls.CA_CERT)
    if cert_dir is not None:
        crt, key = tls.client_paths(cert_dir, "mcc")
        ctx.load_cert_chain(crt, key)
    return ctx


async def _attack(port: int, ctx: ssl.SSLContext | None) -> tuple[bytes, bool]:
    """Open a connection (TLS with ctx, or plain TCP), send commands and a subscription, and
    return whatever came back within 1 s, and whether the handshake itself failed."""
    payload = b"".join(
        encode(p)
        for p in (
            ClearWaypoints(1),
            AddWaypoint(2, LAT0 + 5e-4, LON0),
            SetMode(3, int(Mode.CALIBRATE)),
            SetDifferential(4, 1.0, 0.5),
            Subscribe(5, int(SensorId.POSE), 1),
            GetMode(6),
        )
    )
    try:
        if ctx is None:
            reader, writer = await asyncio.open_connection("127.0.0.1", port)
        else:
            reader, writer = await asyncio.open_connection(
                "127.0.0.1", port, ssl=ctx, server_hostname="127.0.0.1"
            )
    except (ssl.SSLError, ConnectionError):
        return b"", True
    got = b""
    try:
        writer.write(payload)
        await writer.drain()
        deadline = time.monotonic() + 1.0
        while (left := deadline - time.monotonic()) > 0:
            data = await asyncio.wait_for(reader.read(4096), left)
            if not data:
                break
            got += data
    except (TimeoutError, ssl.SSLError, ConnectionError):
        pass
    finally:
        writer.close()
        with contextlib.suppress(ssl.SSLError, ConnectionError):
            await writer.wait_closed()
    return got, False


# --------------------------------------------------------------------------- handshakes


def test_valid_client_reads_and_commands(keys: Keys) -> None:
    async def test(server: MccServer, robot: FakeRobot) -> None:
        ctx = tls.client_context(keys.good)
        async with await MccClient.connect(
            "127.0.0.1", server.port, ssl=ctx, keepalive_s=None
        ) as mcc:
            assert await mcc.get_mode() == Mode.MANUAL
            assert (await mcc.get_waypoints()).points == tuple(ROUTE)
            await mcc.subscribe(SensorId.POSE, hz=100)
            first = await asyncio.wait_for(anext(mcc.statuses()), 3.0)
            assert first.status.SENSOR == SensorId.POSE
            await mcc.add_waypoint(LAT0 + 3e-4, LON0)
            assert len(robot.waypoints()) == 4
            writer_ssl = mcc._writer.get_extra_info("ssl_object")
            assert writer_ssl.version() in ("TLSv1.2", "TLSv1.3")
            assert tls.peer_name(writer_ssl) == tls.ROBOT_HOSTNAME
        # The robot's certificate name is checked whatever address is dialled.
        async with await MccClient.connect(
            "localhost", server.port, ssl=ctx, server_hostname=tls.ROBOT_HOSTNAME, keepalive_s=None
        ) as mcc:
            assert await mcc.get_mode() == Mode.MANUAL

    run_tls(keys, test)


@pytest.mark.parametrize(
    "who",
    ["no certificate", "no certificate, no verification", "other CA", "other CA, no verification"],
)
def test_unauthenticated_client_can_neither_read_nor_command(keys: Keys, who: str) -> None:
    cert = keys.other if "other CA" in who else None
    verify = None if "no verification" in who else keys.good

    async def test(server: MccServer, robot: FakeRobot) -> None:
        before = _snapshot(robot)
        got, _ = await _attack(server.port, _attacker_context(cert, verify=verify))
        assert got == b""  # not one response, status or error packet
        assert _snapshot(robot) == before
        assert robot.last_heard_wall == float("-inf")  # no request reached the server
        assert server.client_count == 0
        # The client library reports it as a lost connection, never as an answer.
        try:
            mcc = await MccClient.connect(
                "127.0.0.1",
                server.port,
                ssl=_attacker_context(cert, verify=verify),
                server_hostname="127.0.0.1",
                keepalive_s=None,
            )
        except (ssl.SSLError, ConnectionError):
            pass
        else:
            with pytest.raises(ConnectionLost):
                await asyncio.wait_for(mcc.clear_waypoints(), 3.0)
            await mcc.close()
        assert _snapshot(robot) == before
        # ...while a client with a certificate of the robot's CA still gets in.
        async with await MccClient.connect(
            "127.0.0.1", server.port, ssl=tls.client_context(keys.good), keepalive_s=None
        ) as good:
            assert (await good.get_waypoints()).points == tuple(ROUTE)

    run_tls(keys, test)


def test_plain_tcp_client_gets_nothing_from_a_tls_server(keys: Keys) -> None:
    async def test(server: MccServer, robot: FakeRobot) -> None:
        before = _snapshot(robot)
        got, _ = await _attack(server.port, None)
        assert got == b"" or not got.startswith(b"\x01")  # at most a TLS alert, no response
        assert b"\xff\x13" not in got  # no Pose status
        assert _snapshot(robot) == before
        assert robot.last_heard_wall == float("-inf")

    run_tls(keys, test)


def test_client_refuses_a_robot_of_another_ca(keys: Keys) -> None:
    async def main_() -> None:
        robot = FakeRobot()
        async with MccServer(robot, "127.0.0.1", 0, ssl=tls.server_context(keys.other)) as server:
            with pytest.raises(ssl.SSLCertVerificationError):
                await MccClient.connect(
                    "127.0.0.1", server.port, ssl=tls.client_context(keys.good), keepalive_s=None
                )
            with pytest.raises(ssl.SSLCertVerificationError):  # wrong certificate name
                await MccClient.connect(
                    "127.0.0.1",
                    server.port,
                    ssl=tls.client_context(keys.other),
                    server_hostname="some-other-robot",
                    keepalive_s=None,
                )

    asyncio.run(main_())


def test_allowlist_refuses_other_clients_of_the_ca(keys: Keys) -> None:
    async def test(server: MccServer, robot: FakeRobot) -> None:
        assert server.allowed_clients == frozenset({"mcc"})
        before = _snapshot(robot)
        laptop = await MccClient.connect(
            "127.0.0.1", server.port, ssl=tls.client_context(keys.good, "laptop"), keepalive_s=None
        )
        with pytest.raises(ConnectionLost):
            await asyncio.wait_for(laptop.clear_waypoints(), 3.0)
        await laptop.close()
        assert server.refused_clients == 1
        assert _snapshot(robot) == before
        assert robot.last_heard_wall == float("-inf")
        async with await MccClient.connect(
            "127.0.0.1", server.port, ssl=tls.client_context(keys.good, "mcc"), keepalive_s=None
        ) as mcc:
            await mcc.clear_waypoints()
        assert robot.waypoints() == ()

    run_tls(keys, test, allowed=frozenset({"mcc"}))


def test_allowlist_refusal_is_logged_and_explained(
    keys: Keys, caplog: pytest.LogCaptureFixture
) -> None:
    """The robot logs whom it refused (the certificate subject); the client says why."""

    async def test(server: MccServer, robot: FakeRobot) -> None:
        laptop = await MccClient.connect(
            "127.0.0.1", server.port, ssl=tls.client_context(keys.good, "laptop"), keepalive_s=None
        )
        with pytest.raises(ConnectionLost, match="allow-client"):
            await asyncio.wait_for(laptop.get_mode(), 10.0)
        await laptop.close()

    with caplog.at_level("WARNING", logger="altar.server"):
        run_tls(keys, test, allowed=frozenset({"mcc"}))
    refusals = [r.getMessage() for r in caplog.records if "allowlist" in r.getMessage()]
    assert len(refusals) == 1
    assert "CN=laptop, O=ALTAR" in refusals[0] and "127.0.0.1:" in refusals[0]


def test_plain_client_of_a_tls_robot_is_told_at_once(
    keys: Keys, caplog: pytest.LogCaptureFixture, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A plain MCC's first request (2 bytes, shorter than a TLS record header) used to wait for
    the handshake timeout. With that timeout made an hour, the answer must still come: the
    server looks at the first byte, logs the refusal and answers a TLS alert, which the client
    names."""
    import altar.server

    monkeypatch.setattr(altar.server, "TLS_HANDSHAKE_TIMEOUT_S", 3600.0)

    async def test(server: MccServer, robot: FakeRobot) -> None:
        before = _snapshot(robot)
        plain = await MccClient.connect("127.0.0.1", server.port, keepalive_s=None)
        with pytest.raises(ConnectionLost, match="serves mutual TLS"):
            await asyncio.wait_for(plain.get_mode(), 15.0)
        await plain.close()
        assert _snapshot(robot) == before and robot.last_heard_wall == float("-inf")
        # and the gate lets TLS through as before
        async with await MccClient.connect(
            "127.0.0.1", server.port, ssl=tls.client_context(keys.good), keepalive_s=None
        ) as mcc:
            assert await mcc.get_mode() == Mode.MANUAL

    with caplog.at_level("WARNING", logger="altar.server"):
        run_tls(keys, test)
    assert any("plain TCP client" in r.getMessage() for r in caplog.records)


def test_tls_client_of_a_plain_robot_is_told_so(keys: Keys) -> None:
    async def main_() -> None:
        async with MccServer(FakeRobot(), "127.0.0.1", 0) as server:
            with pytest.raises(ConnectionResetError, match="does not seem to serve TLS"):
                await MccClient.connect(
                    "127.0.0.1",
                    server.port,
                    ssl=tls.client_context(keys.good),
                    server_hostname=tls.ROBOT_HOSTNAME,
                    keepalive_s=None,
                )

    asyncio.run(main_())


def test_half_open_connections_end_with_the_server(
    keys: Keys, caplog: pytest.LogCaptureFixture, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A connection that sends nothing is closed when the server closes (no socket left behind);
    one that starts a handshake and stalls is dropped at the handshake timeout, and logged."""
    import altar.server

    monkeypatch.setattr(altar.server, "TLS_HANDSHAKE_TIMEOUT_S", 0.3)

    async def main_() -> None:
        server = MccServer(FakeRobot(), "127.0.0.1", 0, ssl=tls.server_context(keys.good))
        await server.start()
        stalled_r, stalled_w = await asyncio.open_connection("127.0.0.1", server.port)
        stalled_w.write(b"\x16")  # a TLS record begins, and nothing follows
        assert await asyncio.wait_for(stalled_r.read(100), 20.0) == b""
        silent_r, silent_w = await asyncio.open_connection("127.0.0.1", server.port)

        async def gated() -> None:
            while not server._gates:  # accepted, waiting for its first byte
                await asyncio.sleep(0.01)

        await asyncio.wait_for(gated(), 20.0)
        await server.close()
        with contextlib.suppress(ConnectionResetError):
            assert await asyncio.wait_for(silent_r.read(100), 20.0) == b""
        assert not server._gates
        for w in (stalled_w, silent_w):
            w.close()

    with caplog.at_level("WARNING", logger="altar.server"):
        asyncio.run(main_())
    assert any("taking longer than 0.3 s" in r.getMessage() for r in caplog.records)


def test_failed_handshake_is_logged(keys: Keys, caplog: pytest.LogCaptureFixture) -> None:
    async def test(server: MccServer, robot: FakeRobot) -> None:
        got, _ = await _attack(server.port, _attacker_context(keys.other, verify=None))
        assert got == b""

    with caplog.at_level("WARNING", logger="altar.server"):
        run_tls(keys, test)
    assert any("TLS handshake with 127.0.0.1:" in r.getMessage() for r in caplog.records)


def test_allowlist_given_to_the_server(keys: Keys) -> None:
    async def main_() -> None:
        robot = FakeRobot()
        ctx = tls.server_context(keys.good)
        async with MccServer(
            robot, "127.0.0.1", 0, ssl=ctx, allowed_clients=frozenset({"laptop"})
        ) as server:
            mcc = await MccClient.connect(
                "127.0.0.1", server.port, ssl=tls.client_context(keys.good), keepalive_s=None
            )
            with pytest.raises(ConnectionLost):
                await asyncio.wait_for(mcc.get_mode(), 3.0)
            await mcc.close()
            async with await MccClient.connect(
                "127.0.0.1",
                server.port,
                ssl=tls.client_context(keys.good, "laptop"),
                keepalive_s=None,
            ) as laptop:
                assert await laptop.get_mode() == Mode.MANUAL
            assert server.refused_clients == 1

    asyncio.run(main_())
    with pytest.raises(ValueError, match="TLS context"):
        MccServer(FakeRobot(), allowed_clients=frozenset({"mcc"}))


def test_context_settings(keys: Keys) -> None:
    s = tls.server_context(keys.good)
    c = tls.client_context(keys.good, "laptop")
    assert s.verify_mode == ssl.CERT_REQUIRED and c.verify_mode == ssl.CERT_REQUIRED
    assert c.check_hostname
    assert s.minimum_version == c.minimum_version == ssl.TLSVersion.TLSv1_2
    assert tls.allowed_clients_of(s) is None
    with pytest.raises(tls.TlsError, match=r"nobody\.crt"):
        tls.client_context(keys.good, "nobody")


# --------------------------------------------------------------------------- the key folder


def _cn(path: Path) -> str:
    cert = x509.load_pem_x509_certificate(path.read_bytes())
    return str(cert.subject.get_attributes_for_oid(NameOID.COMMON_NAME)[0].value)


def test_key_folder_contents_and_modes(tmp_path: Path) -> None:
    d = tmp_path / "k"
    tls.init_keys(d)
    keys = [d / "ca.key", d / "robot.key", d / "clients" / "mcc.key"]
    crts = [d / "ca.crt", d / "robot.crt", d / "clients" / "mcc.crt"]
    for key in keys:
        assert stat.S_IMODE(key.stat().st_mode) == 0o600, key
    for crt in crts:
        assert stat.S_IMODE(crt.stat().st_mode) & 0o077 in (0o044, 0o004, 0o040, 0), crt
    assert _cn(d / "robot.crt") == "altar-robot"
    assert _cn(d / "clients" / "mcc.crt") == "mcc"
    robot = x509.load_pem_x509_certificate((d / "robot.crt").read_bytes())
    san = robot.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    assert {"altar-robot", "localhost"} <= set(san.get_values_for_type(x509.DNSName))
    assert "127.0.0.1" in {str(a) for a in san.get_values_for_type(x509.IPAddress)}
    ca = x509.load_pem_x509_certificate((d / "ca.crt").read_bytes())
    assert ca.extensions.get_extension_for_class(x509.BasicConstraints).value.ca
    assert robot.issuer == ca.subject
    crt = tls.add_mcc(d, "field-laptop")
    assert crt == d / "clients" / "field-laptop.crt" and _cn(crt) == "field-laptop"
    assert stat.S_IMODE((d / "clients" / "field-laptop.key").stat().st_mode) == 0o600


def test_init_refuses_to_overwrite(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    d = tmp_path / "k"
    assert main(["keys", "init", str(d)]) == 0
    before = {p: p.read_bytes() for p in d.rglob("*") if p.is_file()}
    with pytest.raises(FileExistsError, match=r"ca\.crt"):
        tls.init_keys(d)
    capsys.readouterr()
    assert main(["keys", "init", str(d)]) == 2
    assert "refusing to overwrite the CA" in capsys.readouterr().err
    assert {p: p.read_bytes() for p in d.rglob("*") if p.is_file()} == before
    # A stray robot key in a folder without a CA is not overwritten either.
    e = tmp_path / "e"
    e.mkdir()
    (e / "robot.key").write_text("mine")
    with pytest.raises(FileExistsError, match=r"robot\.key"):
        tls.init_keys(e)
    assert (e / "robot.key").read_text() == "mine" and not (e / "ca.key").exists()


def test_add_mcc_refusals(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    d = tmp_path / "k"
    tls.init_keys(d)
    assert main(["keys", "add-mcc", "ops", "--dir", str(d)]) == 0
    assert "clients/ops.crt" in capsys.readouterr().out
    assert main(["keys", "add-mcc", "ops", "--dir", str(d)]) == 2
    assert "already exists" in capsys.readouterr().err
    for bad in ("", "../x", "a b", "-x", "x" * 65):
        with pytest.raises(ValueError, match="client name"):
            tls.add_mcc(d, bad)
    with pytest.raises(tls.TlsError, match=r"ca\.crt"):
        tls.add_mcc(tmp_path / "none", "ops")


# --------------------------------------------------------------------------- listening policy


@pytest.mark.parametrize("host", ["127.0.0.1", "127.1.2.3", "localhost", "::1", "[::1]"])
def test_loopback_needs_no_tls(host: str) -> None:
    tls.require_tls_for(host, None, False)


@pytest.mark.parametrize("host", ["0.0.0.0", "", "192.168.1.20", "::", "robot.local"])
def test_non_loopback_without_tls_is_refused(host: str, tmp_path: Path) -> None:
    with pytest.raises(ValueError, match=r"without TLS.*--insecure"):
        tls.require_tls_for(host, None, False)
    tls.require_tls_for(host, tmp_path, False)
    tls.require_tls_for(host, None, True)


def test_serve_fake_refuses_a_wide_bind_without_tls(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["serve-fake", "--listen", "0.0.0.0:0"]) == 2
    assert "without TLS" in capsys.readouterr().err
    assert main(["serve-fake", "--allow-client", "mcc"]) == 2
    assert "--allow-client needs --tls" in capsys.readouterr().err


# --------------------------------------------------------------------------- altar mcc --tls


class _TlsServerThread:
    def __init__(self, context: ssl.SSLContext) -> None:
        self.robot = FakeRobot()
        self.port = 0
        self._context = context
        self._ready = threading.Event()
        self._loop = asyncio.new_event_loop()
        self._stop: asyncio.Event | None = None
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()
        assert self._ready.wait(5.0)

    def _run(self) -> None:
        async def serve() -> None:
            self._stop = asyncio.Event()
            async with MccServer(self.robot, "127.0.0.1", 0, ssl=self._context) as server:
                self.port = server.port
                self._ready.set()
                await self._stop.wait()

        self._loop.run_until_complete(serve())
        self._loop.close()

    def close(self) -> None:
        assert self._stop is not None
        self._loop.call_soon_threadsafe(self._stop.set)
        self._thread.join(5.0)


@pytest.fixture
def tls_srv(keys: Keys) -> Iterator[_TlsServerThread]:
    s = _TlsServerThread(tls.server_context(keys.good))
    yield s
    s.close()


def test_mcc_cli_over_tls(
    keys: Keys, tls_srv: _TlsServerThread, capsys: pytest.CaptureFixture[str]
) -> None:
    port = str(tls_srv.port)
    base = ["mcc", "--port", port, "--timeout", "3"]
    assert main([*base, "--tls", str(keys.good), "waypoint", "add", "57.0147", "9.986"]) == 0
    assert main([*base, "--tls", str(keys.good), "--tls-name", "laptop", "mode", "get"]) == 0
    assert capsys.readouterr().out.splitlines()[-1] == "manual"
    assert len(tls_srv.robot.waypoints()) == 1
    # Without --tls, with another CA's keys or an unknown client name: exit 2, nothing applied.
    assert main([*base, "waypoint", "add", "57.0148", "9.986"]) == 2
    assert "serves mutual TLS" in capsys.readouterr().err
    assert main([*base, "--tls", str(keys.other), "waypoint", "clear"]) == 2
    assert main([*base, "--tls", str(keys.good), "--tls-name", "nobody", "waypoint", "clear"]) == 2
    assert "nobody.crt" in capsys.readouterr().err
    assert len(tls_srv.robot.waypoints()) == 1


# --------------------------------------------------------------------------- the dashboard's link


def test_dashboard_link_over_tls(keys: Keys) -> None:
    from altar.dashboard.link import Backoff, RobotLink
    from altar.dashboard.telemetry import Telemetry

    async def test(server: MccServer, robot: FakeRobot) -> None:
        events: list[dict[str, Any]] = []
        link = RobotLink(
            "127.0.0.1",
            server.port,
            Telemetry(),
            events.append,
            backoff=Backoff(0.05, 2.0, 0.2),
            ssl=tls.client_context(keys.good),
            server_hostname=tls.ROBOT_HOSTNAME,
        )
        task = asyncio.create_task(link.run())
        try:
            deadline = time.monotonic() + 5.0
            while link.telemetry.pose is None and time.monotonic() < deadline:
                await asyncio.sleep(0.02)
            assert link.state == "connected" and link.telemetry.pose is not None
            assert (await link.command("clear_waypoints", {}))["ok"]
            assert robot.waypoints() == ()
        finally:
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await task

    run_tls(keys, test)


def test_dashboard_cli_checks_the_key_folder(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    args = ["dashboard", "--robot", "127.0.0.1:7310", "--tls", str(tmp_path / "none")]
    assert main(args) == 2
    assert "ca.crt" in capsys.readouterr().err
