"""The state directory on disk and the runtime that comes back from it: atomic writes keeping
the previous good copy, the fall-back to it, the kept route, cursor, origin, geofence and
parameters, the calibration's default file, and system error 0x09 until an MCC commands."""

from __future__ import annotations

import asyncio
import logging
import os
from pathlib import Path

import pytest

from altar.cli import main
from altar.client import MccClient
from altar.estimation.calibration import CompassCalibration, dump_calibration
from altar.mission.state import RobotState, dump_state
from altar.protocol import SystemErrorCode
from altar.runtime.clock import ScaledClock
from altar.runtime.planner_node import PlannerConfig
from altar.runtime.runtime import Runtime, RuntimeConfig
from altar.runtime.state_store import (
    STATE_FILE,
    StateFileError,
    StateStore,
    atomic_write,
    load_with_fallback,
    previous_path,
)

ORIGIN = (57.0147, 9.986)
ROUTE = [(57.0147, 9.986), (57.0148, 9.9862), (57.0149, 9.9861), (57.0150, 9.9863)]


def test_atomic_write_keeps_the_previous_copy(tmp_path):
    f = tmp_path / "x.txt"
    atomic_write(f, "one")
    atomic_write(f, "two")
    assert f.read_text() == "two" and previous_path(f).read_text() == "one"
    assert not list(tmp_path.glob("*.tmp"))
    atomic_write(f, "three", keep_previous=False)
    assert previous_path(f).read_text() == "one"


def test_a_bad_file_falls_back_to_the_previous_good_copy(tmp_path, caplog):
    store = StateStore(tmp_path)
    assert store.load().value is None  # nothing kept yet
    good = RobotState(origin=ORIGIN, route=tuple(ROUTE[:2]))
    store.save(good)
    store.save(RobotState(origin=ORIGIN, route=tuple(ROUTE)))
    path = tmp_path / STATE_FILE
    path.write_text(path.read_text()[:40])  # truncated
    with caplog.at_level(logging.WARNING):
        loaded = StateStore(tmp_path).load()
    assert loaded.value == good and loaded.fell_back and loaded.path == previous_path(path)
    assert "previous good copy" in caplog.text and STATE_FILE in caplog.text
    # The next write keeps the good copy as the previous one, not the bad file.
    s2 = StateStore(tmp_path)
    s2.load()
    s2.save(RobotState(origin=ORIGIN, route=tuple(ROUTE[:3])))
    assert StateStore(tmp_path).load().value.route == tuple(ROUTE[:3])
    assert load_with_fallback(previous_path(path), lambda t: t).value == dump_state(good)


def test_no_good_copy_names_the_file(tmp_path):
    path = tmp_path / STATE_FILE
    path.write_bytes(b"\x00\xff garbage")
    with pytest.raises(StateFileError, match=str(path)):
        StateStore(tmp_path).load()
    previous_path(path).write_text("{}")
    with pytest.raises(StateFileError, match="previous copy"):
        StateStore(tmp_path).load()


def _runtime(state_dir, **kw):
    config = RuntimeConfig(
        planner=PlannerConfig(**kw.pop("planner", {})),
        state_dir=state_dir,
        calibration_path=state_dir / "calibration.toml",
        **kw,
    )
    return Runtime(config, ScaledClock(1.0, 0.05))


def test_route_cursor_origin_and_parameters_survive_a_restart(tmp_path):
    r = _runtime(tmp_path)
    assert not r.session.restart_pending  # nothing kept: a first start
    for lat, lon in ROUTE:
        assert r.planner.add_waypoint(lat, lon) == (0, "")
    r.planner.route.select(2)
    r.save_state()
    r._parameter_set("SPEED_SCALE", 0.5)
    again = _runtime(tmp_path)
    assert again.planner.get_waypoints() == ROUTE
    assert again.planner.route.cursor == 2
    assert again.planner.origin == ROUTE[0]  # the first waypoint's, as before the crash
    assert again.planner.route.waypoints == r.planner.route.waypoints
    assert again.controller.chain.speed_scale == 0.5
    assert again.controller.mode == 2 and again.session.restart_pending
    # A clear is kept too.
    again.planner.clear_waypoints()
    third = _runtime(tmp_path)
    assert third.planner.get_waypoints() == [] and third.planner.origin is None


def test_the_geofence_is_kept_and_a_configured_one_wins(tmp_path):
    fence = ((57.0, 9.9), (57.0, 10.1), (57.1, 10.1), (57.1, 9.9))
    r = _runtime(
        tmp_path,
        planner={"origin": ORIGIN, "geofence": fence},
        geofence_source="field.geojson",
    )
    r.planner.add_waypoint(*ROUTE[1])
    kept = _runtime(tmp_path)  # configured without a geofence: the kept one applies
    assert kept.config.planner.geofence == fence and kept.config.geofence_source == "field.geojson"
    assert kept.planner.add_waypoint(57.2, 9.95)[0] == 0x03  # outside the kept fence
    other = ((57.0, 9.9), (57.0, 10.0), (57.05, 10.0))
    wins = _runtime(tmp_path, planner={"origin": ORIGIN, "geofence": other})
    assert wins.config.planner.geofence == other


def test_a_garbled_calibration_falls_back_and_announces_the_restart(tmp_path):
    cal = tmp_path / "calibration.toml"
    cal.write_text(dump_calibration(CompassCalibration(heading_offset_deg=3.5)))
    atomic_write(cal, dump_calibration(CompassCalibration(heading_offset_deg=4.5)))
    cal.write_text("heading_offset_deg = [\n")
    r = _runtime(tmp_path)
    assert r.controller.calibration.heading_offset_deg == 3.5
    assert r.session.restart_pending


def test_a_bad_state_with_no_good_copy_exits_2_naming_the_file(tmp_path, capsys):
    (tmp_path / STATE_FILE).write_text('{"format": "altar-robot-state", "version": 1, "rou')
    assert main(["robot", "--state", str(tmp_path), "--listen", "127.0.0.1:0"]) == 2
    err = capsys.readouterr().err
    assert str(tmp_path / STATE_FILE) in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1


def test_0x09_to_each_new_client_and_every_second_until_a_command(tmp_path):
    _runtime(tmp_path).planner.add_waypoint(*ROUTE[0])

    async def scenario():
        r = _runtime(tmp_path, listen_port=0)
        task = asyncio.create_task(r.run())
        server = await r.start_server()
        try:
            reader, writer = await asyncio.open_connection("127.0.0.1", server.port)
            # The very first bytes a newcomer reads: [0x00][0x09].
            assert await asyncio.wait_for(reader.readexactly(2), 5) == bytes([0, 0x09])
            writer.close()
            errors: list[int] = []
            c = await MccClient.connect("127.0.0.1", server.port, on_system_error=errors.append)
            loop = asyncio.get_running_loop()
            deadline = loop.time() + 10
            while errors.count(0x09) < 3 and loop.time() < deadline:
                await asyncio.sleep(0.05)
            assert errors.count(0x09) >= 3  # on connecting, then every 1 s
            await c.set_mode(2)  # a commanding request, accepted
            n = len(errors)
            await asyncio.sleep(1.5)
            assert len(errors) == n
            c2 = await MccClient.connect("127.0.0.1", server.port, on_system_error=errors.append)
            assert await c2.get_mode() == 2 and len(errors) == n
            await c.close()
            await c2.close()
        finally:
            r.request_stop()
            await task
            await server.close()

    asyncio.run(scenario())
    assert int(SystemErrorCode.RUNTIME_RESTARTED) == 0x09


def test_state_is_a_directory(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("")
    with pytest.raises(SystemExit) as exit_:  # argparse's usage error
        main(["robot", "--state", str(f)])
    assert exit_.value.code == 2
    assert "not a directory" in capsys.readouterr().err
    assert os.path.exists(f)


def test_where_the_state_and_the_calibration_live(tmp_path):
    from argparse import Namespace

    from altar.cli.robot_cmd import calibration_file, state_directory

    config = tmp_path / "robot.toml"
    none = Namespace(state_dir=None, config=None, calibration=None)
    assert state_directory(none) is None and calibration_file(none, None) is None
    with_config = Namespace(state_dir=None, config=str(config), calibration=None)
    assert state_directory(with_config) == tmp_path
    assert calibration_file(with_config, None) == tmp_path / "calibration.toml"
    state = Namespace(state_dir=str(tmp_path / "s"), config=str(config), calibration=None)
    assert calibration_file(state, None) == tmp_path / "s" / "calibration.toml"
    assert calibration_file(state, tmp_path / "cfg.toml") == tmp_path / "cfg.toml"
    explicit = Namespace(state_dir=str(tmp_path / "s"), config=None, calibration="c.toml")
    assert calibration_file(explicit, tmp_path / "cfg.toml") == Path("c.toml")


def test_a_garbled_signing_state_falls_back(tmp_path):
    from altar.mavlink.signing import TIMESTAMP_FILE, SigningError, SigningState

    SigningState(100, {(0, 255, 190): 99}).save(tmp_path)
    SigningState(200, {}).save(tmp_path)
    (tmp_path / TIMESTAMP_FILE).write_text('{"timest')
    assert SigningState.load(tmp_path).timestamp == 100
    previous_path(tmp_path / TIMESTAMP_FILE).unlink()
    with pytest.raises(SigningError, match=TIMESTAMP_FILE):
        SigningState.load(tmp_path)
    assert os.stat(tmp_path / TIMESTAMP_FILE).st_mode & 0o777 == 0o600
