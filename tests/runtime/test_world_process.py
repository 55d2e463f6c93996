"""`altar world` in a process of its own, `altar robot --config` against it in another: the robot
runs as on hardware, and a robot killed while driving is stopped by the base's own watchdog; a
robot started again finds the same devices; the world's [faults] reach it (a base reboot)."""

from __future__ import annotations

import asyncio
import contextlib
import os
import signal
import sys
import tomllib
from pathlib import Path

from altar.client import CommandRefused, MccClient
from altar.protocol import DifferentialStatus, Mode, PoseStatus, SensorId

SCENARIO = """
name = "world-process"
origin = { lat = 57.0147, lon = 9.986 }
waypoints = [[0.0, 0.0], [30.0, 0.0]]

[[faults.base]]          # the base reboots while the second robot runs
kind = "reboot"
at_s = 10.0
for_s = 1.0
"""
#: Wall seconds any one step may take on a loaded machine before the test gives up.
STEP_S = 30.0


async def _spawn(*args: str, cwd: Path) -> asyncio.subprocess.Process:
    return await asyncio.create_subprocess_exec(
        sys.executable,
        "-m",
        "altar",
        *args,
        cwd=cwd,
        stdout=asyncio.subprocess.PIPE,
        stderr=asyncio.subprocess.PIPE,
        start_new_session=True,
    )


async def _line_with(proc: asyncio.subprocess.Process, text: bytes) -> bytes:
    assert proc.stdout is not None and proc.stderr is not None
    while True:
        line = await asyncio.wait_for(proc.stdout.readline(), STEP_S)
        if not line:
            raise AssertionError((await proc.stderr.read()).decode())
        if text in line:
            return line


async def _kill(proc: asyncio.subprocess.Process, sig: int = signal.SIGKILL) -> None:
    if proc.returncode is None:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, sig)
        await asyncio.wait_for(proc.wait(), STEP_S)


async def _robot(config: Path, cwd: Path) -> tuple[asyncio.subprocess.Process, MccClient]:
    proc = await _spawn("robot", "--config", str(config), "--no-record", cwd=cwd)
    line = await _line_with(proc, b"MCC port open")
    port = int(line.decode().rsplit(":", 1)[1])
    return proc, await MccClient.connect("127.0.0.1", port)


async def _first(client: MccClient, kind: type, pred=lambda s: True):
    async def wait():
        async for item in client.statuses():
            if isinstance(item.status, kind) and pred(item.status):
                return item.status
        raise AssertionError("the robot closed the connection")

    return await asyncio.wait_for(wait(), STEP_S)


def test_a_killed_robot_is_stopped_by_the_base_watchdog_and_a_new_one_finds_the_devices(
    tmp_path: Path,
) -> None:
    scenario = tmp_path / "world.toml"
    scenario.write_text(SCENARIO, encoding="utf-8")
    out = tmp_path / "robot.toml"

    async def main() -> None:
        world = await _spawn(
            "world",
            "--scenario",
            str(scenario),
            "--robot-toml",
            str(out),
            "--mcc-listen",
            "127.0.0.1:0",
            cwd=tmp_path,
        )
        procs = [world]
        try:
            await _line_with(world, b"robot.toml written")
            config = tomllib.loads(out.read_text(encoding="utf-8"))
            assert config["base"]["host"] == "127.0.0.1"
            assert Path(config["gps"]["port"]).is_symlink()
            robot, c = await _robot(out, tmp_path)
            procs.append(robot)
            pose = await _first_pose(c)
            assert abs(pose.lat_deg - 57.0147) < 1e-5 and pose.position_mode == 3
            # Drive in manual, and kill the runtime while the wheels turn.
            await c.set_mode(Mode.MANUAL)
            await c.subscribe(SensorId.DIFFERENTIAL, hz=10)
            for _ in range(200):
                await c.drive(0.8, 0.0)
                d = await _first(c, DifferentialStatus)
                if d.linear_mps > 0.5:
                    break
            else:
                raise AssertionError("the vehicle never moved")
            # Killed mid-drive: nothing sends the zero command, the base's watchdog must act.
            await _kill(robot)
            await c.close()
            assert world.stderr is not None
            while b"robuBOX watchdog" not in (
                line := await asyncio.wait_for(world.stderr.readline(), STEP_S)
            ):
                assert line, "the world exited"
            # A new runtime on the same devices: the world never stopped, the base watchdog did.
            robot2, c2 = await _robot(out, tmp_path)
            procs.append(robot2)
            await c2.subscribe(SensorId.DIFFERENTIAL, hz=10)
            stopped = await _first(c2, DifferentialStatus, lambda d: abs(d.linear_mps) < 0.01)
            assert abs(stopped.linear_mps) < 0.01
            assert await c2.get_mode() == Mode.MANUAL
            # The world's [faults]: the base reboots; the robot reports it (0x06) and, having
            # read the new base again, gets its statuses back by itself.
            errors = c2.system_errors()
            while await asyncio.wait_for(anext(errors), STEP_S) != 0x06:
                pass
            # The fresh base has no subscriptions: motion reported means they were made again.
            for _ in range(400):
                with contextlib.suppress(CommandRefused):
                    await c2.drive(0.8, 0.0)
                d = await _first(c2, DifferentialStatus)
                if d.linear_mps > 0.5:
                    break
            else:
                raise AssertionError("no motion reported after the base rebooted")
            await c2.close()
            await _kill(robot2, signal.SIGTERM)
            assert robot2.returncode == 0
            await _kill(world, signal.SIGTERM)
            assert world.returncode == 0
            # The symlinks go with the world.
            assert not Path(config["gps"]["port"]).exists()
        finally:
            for p in procs:
                await _kill(p)

    async def _first_pose(c: MccClient) -> PoseStatus:
        await c.subscribe(SensorId.POSE, hz=5)
        pose: PoseStatus = await _first(c, PoseStatus)
        await c.cancel(SensorId.POSE)
        return pose

    asyncio.run(main())


def test_bad_world_arguments_are_one_line_and_exit_2(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    import pytest

    from altar.cli import main

    good = tmp_path / "ok.toml"
    good.write_text(SCENARIO, encoding="utf-8")
    bad = tmp_path / "bad.toml"
    bad.write_text(
        SCENARIO.replace('kind = "reboot"', 'kind = "reboot"\npct = 3'), encoding="utf-8"
    )
    binary = tmp_path / "binary.toml"
    binary.write_bytes(b"\xff\xfe\x00")
    cases = [
        (["--scenario", str(binary), "--robot-toml", str(tmp_path / "o.toml")], "not UTF-8"),
        (["--scenario", str(tmp_path / "none.toml"), "--robot-toml", str(tmp_path / "o.toml")],
         "cannot read"),
        (["--scenario", str(bad), "--robot-toml", str(tmp_path / "o.toml")],
         "faults.base[0].pct"),
        (["--scenario", str(good), "--robot-toml", str(tmp_path / "no" / "o.toml")],
         "no directory"),
        (["--scenario", str(good), "--robot-toml", str(tmp_path)], "is a directory"),
    ]  # fmt: skip
    for args, text in cases:
        assert main(["world", *args]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and text in err, err
    with pytest.raises(SystemExit) as e:
        main(["world", "--scenario", str(good), "--robot-toml", "o.toml", "--base-port", "99999"])
    assert e.value.code == 2
    assert not (tmp_path / "o.toml").exists()
