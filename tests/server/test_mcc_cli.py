"""`altar mcc` against the in-memory robot served from a background thread, and `altar netcalc`."""

from __future__ import annotations

import asyncio
import json
import socket
import threading
from collections.abc import Iterator
from pathlib import Path

import pytest

from altar.cli import main
from altar.fake_robot import FakeRobot, FakeRobotParams
from altar.geo import LocalFrame
from altar.protocol import Mode
from altar.server import MccServer

F = LocalFrame.at(57.0147, 9.9860)


class ServerThread:
    def __init__(self, params: FakeRobotParams) -> None:
        self.robot = FakeRobot(params)
        self.port = 0
        self._ready = threading.Event()
        self._loop = asyncio.new_event_loop()
        self._stop: asyncio.Event | None = None
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()
        assert self._ready.wait(5.0)

    def _run(self) -> None:
        async def serve() -> None:
            self._stop = asyncio.Event()
            async with MccServer(self.robot, "127.0.0.1", 0) as server:
                self.port = server.port
                self._ready.set()
                await self._stop.wait()

        self._loop.run_until_complete(serve())

    def close(self) -> None:
        assert self._stop is not None
        self._loop.call_soon_threadsafe(self._stop.set)
        self._thread.join(5.0)


@pytest.fixture
def srv() -> Iterator[ServerThread]:
    s = ServerThread(FakeRobotParams())
    yield s
    s.close()


def mcc(s: ServerThread, *args: str) -> int:
    return main(["mcc", "--port", str(s.port), "--timeout", "3", *args])


def test_waypoint_mode_abort_drive(srv: ServerThread, capsys: pytest.CaptureFixture[str]) -> None:
    lat, lon = F.to_latlon(3.0, 4.0)
    assert mcc(srv, "waypoint", "add", "57.0147", "9.986") == 0
    assert mcc(srv, "waypoint", "add", repr(lat), repr(lon)) == 0
    assert mcc(srv, "waypoint", "add", "57.0147", "200") == 1
    err = capsys.readouterr().err
    assert "0x03 out of range" in err
    assert mcc(srv, "waypoint", "list", "--from", "2") == 0
    assert capsys.readouterr().out.splitlines() == ["n,lat,lon", f"2,{lat!r},{lon!r}"]
    assert mcc(srv, "mode", "set", "auto") == 0
    assert mcc(srv, "mode", "get") == 0
    assert capsys.readouterr().out.splitlines()[-1] == "auto"
    assert mcc(srv, "abort") == 0
    assert srv.robot.mode() == Mode.MANUAL and len(srv.robot.waypoints()) == 2
    assert mcc(srv, "drive", "1.0", "0.2", "--for", "0.6") == 0
    assert srv.robot.state.y_m > 0.2  # moved north while driven
    assert mcc(srv, "drive", "3.0", "0") == 1
    assert mcc(srv, "waypoint", "clear") == 0
    assert srv.robot.waypoints() == ()


def test_subscribe_prints_json_lines(srv: ServerThread, capsys: pytest.CaptureFixture[str]) -> None:
    assert mcc(srv, "subscribe", "gps", "pose", "battery", "--hz", "50", "--count", "9") == 0
    lines = [json.loads(x) for x in capsys.readouterr().out.splitlines()]
    assert len(lines) == 9
    sensors = {x["sensor"] for x in lines}
    assert sensors == {"gps", "pose", "battery"}
    gps = next(x for x in lines if x["sensor"] == "gps")
    assert set(gps) == {"t", "sensor", "lat", "lon"} and abs(gps["lat"] - 57.0147) < 1e-6
    battery = next(x for x in lines if x["sensor"] == "battery")
    assert set(battery) == {"t", "sensor", "state", "remainingPower"}


def test_subscribe_diagnostics_prints_nan_as_null(
    srv: ServerThread, capsys: pytest.CaptureFixture[str]
) -> None:
    # The in-memory robot has no chain: latency and clock offset unknown (NaN → null), no RTCM,
    # the default lever arm and scales, nothing settled, learnt or suspected.
    assert mcc(srv, "subscribe", "diagnostics", "--hz", "50", "--count", "2") == 0
    lines = [json.loads(x) for x in capsys.readouterr().out.splitlines()]
    assert len(lines) == 2
    d = lines[0]
    assert d["sensor"] == "diagnostics"
    assert d["gps_latency_s"] is None and d["clock_offset_s"] is None
    assert d["correction_age_s"] is None
    assert (d["antenna_x_m"], d["antenna_y_m"]) == (0.0, 0.0)
    assert (d["yaw_rate_scale"], d["speed_scale"], d["flags"], d["suspect"]) == (1.0, 1.0, 0, 0)


def test_route_send_all_or_nothing(
    srv: ServerThread, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    pts = [F.to_latlon(x, y) for x, y in ((0, 0), (10, 0), (10, 0.05), (10, 10))]
    good = tmp_path / "route.csv"
    good.write_text("lat,lon\n" + "".join(f"{a!r},{b!r}\n" for a, b in pts))
    assert mcc(srv, "route", "send", str(good), "--start") == 0
    assert "3 waypoints (1 merged" in capsys.readouterr().out
    assert len(srv.robot.waypoints()) == 3 and srv.robot.mode() == Mode.AUTO
    # In auto: refused without --force.
    assert mcc(srv, "route", "send", str(good)) == 1
    assert "--force" in capsys.readouterr().err
    # A waypoint the robot refuses: the list is cleared and the waypoint named.
    toml = tmp_path / "route.toml"
    far = F.to_latlon(0.0, 2500.0)
    toml.write_text(f"waypoints_geo = [[{pts[0][0]!r}, {pts[0][1]!r}], [{far[0]!r}, {far[1]!r}]]\n")
    assert mcc(srv, "route", "send", str(toml), "--force") == 1
    assert "waypoint 2" in capsys.readouterr().err
    assert srv.robot.waypoints() == () and srv.robot.mode() == Mode.MANUAL
    # A bad line is caught before anything is sent.
    bad = tmp_path / "bad.csv"
    bad.write_text("lat,lon\n57.0,9.9\n95.0,9.9\n")
    assert mcc(srv, "route", "send", str(bad)) == 2
    assert "line 3" in capsys.readouterr().err


def test_log_position_appends_pose(
    srv: ServerThread, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "logged.csv"
    assert mcc(srv, "log-position", str(out)) == 0
    assert mcc(srv, "log-position", str(out)) == 0
    rows = out.read_text().splitlines()
    assert rows[0] == "lat,lon" and len(rows) == 3
    assert abs(float(rows[1].split(",")[0]) - 57.0147) < 1e-6
    assert '"source": "pose"' in capsys.readouterr().out


def test_connection_refused_exits_2(capsys: pytest.CaptureFixture[str]) -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    assert main(["mcc", "--port", str(port), "mode", "get"]) == 2
    assert "cannot connect" in capsys.readouterr().err


def test_netcalc_matches_the_worksheets(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["netcalc", "--seconds", "0.5"]) == 0
    out = capsys.readouterr().out
    assert "|   high | 20 |             18+10+10 |    34.880 |                    34.880 |" in out
    assert "20.14 ms" in out and "2.52 ms" in out and "10.640" in out
