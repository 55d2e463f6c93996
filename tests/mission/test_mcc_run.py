"""`altar mcc run` against simulated robots on 127.0.0.1: the byte-level `altar robot --scenario`
(the link outlives the robot's link timeout), and the in-process runtime for the endings."""

from __future__ import annotations

import asyncio
import subprocess
import sys
import time
from pathlib import Path

import pytest

from altar.cli import main
from altar.geo import LocalFrame
from altar.protocol import GuidanceFlag
from altar.runtime.inprocess import InProcessRobot
from altar.sim.scenario import parse_scenario

ORIGIN = (57.0147, 9.986)


def _route_csv(path: Path, points_m: list[tuple[float, float]]) -> Path:
    frame = LocalFrame.at(*ORIGIN)
    lines = ["lat,lon"]
    for x, y in points_m:
        lat, lon = frame.to_latlon(x, y)
        lines.append(f"{lat!r},{lon!r}")
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def _scenario(**sensors: object):
    return parse_scenario(
        {
            "origin": {"lat": ORIGIN[0], "lon": ORIGIN[1]},
            "waypoints": [[0, 0], [10, 0]],
            "controller": "helmsman",
            "sensors": sensors,
        }
    )


def test_run_keeps_the_link_past_the_robots_link_timeout(tmp_path, capsys):
    scenario = tmp_path / "line.toml"
    scenario.write_text(
        "origin = { lat = 57.0147, lon = 9.986 }\nwaypoints = [[0, 0], [12, 0]]\n"
        'controller = "helmsman"\n',
        encoding="utf-8",
    )
    route = _route_csv(tmp_path / "route.csv", [(0.0, 0.0), (6.0, 0.0), (12.0, 0.0)])
    proc = subprocess.Popen(
        [
            *(sys.executable, "-m", "altar", "robot", "--scenario", str(scenario)),
            *("--calibrated", "--time-scale", "4", "--listen", "127.0.0.1:0"),
            *("--link-timeout", "1"),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert proc.stdout is not None
        deadline = time.monotonic() + 20
        line = ""
        while "MCC port open" not in line and time.monotonic() < deadline:
            line = proc.stdout.readline()
        port = line.strip().rsplit(":", 1)[1]
        t0 = time.monotonic()
        rc = main(["mcc", "--robot", f"127.0.0.1:{port}", "run", str(route), "--hz", "10"])
        wall = time.monotonic() - t0
    finally:
        proc.terminate()
        proc.wait(10)
    out, err = capsys.readouterr()
    assert rc == 0, err
    # 12 m at the top speed takes 1.16 s at 4×: past the robot's link timeout (a one-shot MCC
    # would have been lost by then).
    assert wall > 1.0
    assert "finished: 2 segments, 12.0 m" in out
    lines = [ln for ln in err.splitlines() if ln.startswith("segment ")]
    assert lines[0].startswith("segment 1/2") and lines[-1].startswith("segment 2/2  100.0 %")
    assert "route sent: 3 waypoints" in err


def _run_against(robot_setup, argv_tail, scenario, config=None):
    """Run the CLI in a worker thread (its own event loop) against an in-process robot; the
    coroutine `robot_setup(robot)` acts on the robot meanwhile."""

    async def go():
        async with InProcessRobot(scenario, time_scale=10.0, config=config) as robot:
            cli = asyncio.create_task(
                asyncio.to_thread(
                    main, ["mcc", "--port", str(robot.port), "--timeout", "3", "run", *argv_tail]
                )
            )
            await robot_setup(robot)
            return await asyncio.wait_for(cli, 60)

    return asyncio.run(go())


async def _until_auto(robot, limit_s=10.0):
    for _ in range(int(limit_s / 0.01)):
        g = robot.runtime.controller.guidance
        if g is not None and g.flags & GuidanceFlag.ROUTE_ACTIVE:
            return
        await asyncio.sleep(0.01)
    raise AssertionError("the route never became active")


def test_failsafe_stop_exits_3_naming_the_system_error(tmp_path, capsys):
    route = _route_csv(tmp_path / "r.csv", [(0.0, 0.0), (40.0, 0.0)])

    async def nothing(robot):
        return None

    # RTK float from 3 s on: with require_rtk_fixed the robot stops (0x04 then 0x08).
    rc = _run_against(nothing, [str(route)], _scenario(rtk_float=[[3.0, 60.0]]))
    err = capsys.readouterr().err
    assert rc == 3, err
    assert "failsafe stop: 0x04 RTK lost, then 0x08 safety stop taken" in err
    assert "at segment 1/1" in err


def test_restart_0x09_exits_4(tmp_path, capsys):
    route = _route_csv(tmp_path / "r.csv", [(0.0, 0.0), (40.0, 0.0)])

    async def restart(robot):
        await _until_auto(robot)
        robot.runtime.server.broadcast_error(0x09)

    rc = _run_against(restart, [str(route)], _scenario())
    err = capsys.readouterr().err
    assert rc == 4, err
    assert "restarted (system error 0x09)" in err


def test_lost_link_exits_4(tmp_path, capsys):
    route = _route_csv(tmp_path / "r.csv", [(0.0, 0.0), (40.0, 0.0)])

    async def cut(robot):
        await _until_auto(robot)
        await robot.runtime.server.close()

    rc = _run_against(cut, [str(route)], _scenario())
    err = capsys.readouterr().err
    assert rc == 4, err
    assert "link to the robot lost" in err


def test_abort_from_another_mcc_exits_1(tmp_path, capsys):
    route = _route_csv(tmp_path / "r.csv", [(0.0, 0.0), (40.0, 0.0)])

    async def abort(robot):
        await _until_auto(robot)
        robot.runtime.controller.abort()

    rc = _run_against(abort, [str(route)], _scenario())
    err = capsys.readouterr().err
    assert rc == 1, err
    assert "left auto (mode 2)" in err


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--robot", "nowhere", "run", "r.csv"], "is not HOST:PORT"),
        (["--robot", "127.0.0.1:7310", "--port", "7311", "run", "r.csv"], "disagrees"),
        (["run", "one.csv"], "at least two waypoints"),
        (["run", "missing.csv"], "cannot read route file"),
    ],
)
def test_usage_errors_exit_2(tmp_path, monkeypatch, capsys, argv, message):
    monkeypatch.chdir(tmp_path)
    _route_csv(tmp_path / "r.csv", [(0.0, 0.0), (5.0, 0.0)])
    _route_csv(tmp_path / "one.csv", [(0.0, 0.0)])
    with pytest.raises(SystemExit) as e:
        rc = main(["mcc", *argv])
        raise SystemExit(rc)
    assert e.value.code == 2
    assert message in capsys.readouterr().err


def test_a_0x09_greeting_before_the_route_is_sent_is_not_this_runs(tmp_path, capsys):
    """A restarted robot repeats 0x09 to a new connection until a commanding request is
    accepted (protocol v1.1); those arrive before the route is sent and do not end the run."""
    route = _route_csv(tmp_path / "r.csv", [(0.0, 0.0), (6.0, 0.0)])

    greeted = []

    async def greet(robot):
        # As a restarted robot does: 0x09 to each new connection, before anything else.
        from altar.protocol import SystemErrorPacket, encode

        server = robot.runtime.server
        admit = server._admit

        def admit_and_greet(transport):
            ok = admit(transport)
            if ok:
                transport.write(encode(SystemErrorPacket(0x09)))
                greeted.append(1)
            return ok

        server._admit = admit_and_greet

    rc = _run_against(greet, [str(route)], _scenario())
    out, err = capsys.readouterr()
    assert greeted, "no 0x09 reached the CLI's connection"
    assert rc == 0, err
    assert "finished: 1 segments, 6.0 m" in out
