"""A fleet over the network: three `altar robot --config` runtimes (processes) against one
multi-robot `altar world` on 127.0.0.1, over mutual TLS, driven by `altar fleet run` to the end
of a small field; and the commands' bad options (one line, exit 2)."""

from __future__ import annotations

import asyncio
import contextlib
import io
import json
import os
import re
import signal
import socket
import sys
import tomllib
from pathlib import Path

import pytest

from altar import tls
from altar.cli import main
from altar.client import MccClient
from altar.protocol import PoseStatus, SensorId

DATA = Path(__file__).parent / "data"
FIELD = DATA / "field_36x30.geojson"
SCENARIO = DATA / "team3.toml"
NAMES = ("r1", "r2", "r3")
#: Wall seconds any one step may take on a loaded machine before the test gives up.
STEP_S = 60.0
#: The whole field (about a minute of driving in real time), with room for a loaded machine.
RUN_S = 400.0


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
            raise AssertionError((await proc.stderr.read()).decode()[-3000:])
        if text in line:
            return line


async def _drain(stream: asyncio.StreamReader | None, into: list[bytes]) -> None:
    """Keep a child's pipe empty (a full pipe would block it)."""
    assert stream is not None
    while line := await stream.readline():
        into.append(line)


async def _stop(proc: asyncio.subprocess.Process, sig: int = signal.SIGKILL) -> None:
    if proc.returncode is None:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, sig)
        await asyncio.wait_for(proc.wait(), STEP_S)


async def _rtk_pose(port: int, keys: Path) -> None:
    """Wait until the robot reports an RTK-fixed pose (it can go to auto then); an observer
    connection, which takes no control."""
    ctx = tls.client_context(keys, "mcc")
    c = await MccClient.connect("127.0.0.1", port, ssl=ctx, server_hostname=tls.ROBOT_HOSTNAME)
    try:
        await c.subscribe(SensorId.POSE, hz=5)

        async def fixed() -> None:
            async for item in c.statuses():
                s = item.status
                if isinstance(s, PoseStatus) and s.position_mode == 3:
                    return
            raise AssertionError("the robot closed the connection")

        await asyncio.wait_for(fixed(), STEP_S)
    finally:
        await c.close()


def test_three_runtimes_over_mutual_tls_finish_a_field_under_altar_fleet_run(
    tmp_path: Path,
) -> None:
    keys = tmp_path / "keys"
    tls.init_keys(keys)
    out = tmp_path / "robots"

    async def run() -> None:
        procs: list[asyncio.subprocess.Process] = []
        drains: list[asyncio.Task[None]] = []
        logs: dict[str, list[bytes]] = {}
        try:
            world = await _spawn(
                "world",
                "--scenario",
                str(SCENARIO),
                "--robot-toml-dir",
                str(out),
                "--calibrated",
                "--mcc-listen",
                "127.0.0.1:0",
                "--log-dir",
                str(tmp_path / "truth"),
                cwd=tmp_path,
            )
            procs.append(world)
            await _line_with(world, b"robot.toml files written")
            logs["world"] = []
            drains.append(asyncio.create_task(_drain(world.stderr, logs["world"])))
            ports = {}
            for name in NAMES:
                config = out / f"{name}.toml"
                cfg = tomllib.loads(config.read_text(encoding="utf-8"))
                # Each robot its own devices and state directory, beside its file.
                assert Path(cfg["gps"]["port"]).is_symlink()
                assert cfg["state"]["dir"] == name and (out / name).is_dir()
                robot = await _spawn(
                    "robot",
                    "--config",
                    str(config),
                    "--tls",
                    str(keys),
                    "--no-record",
                    cwd=tmp_path,
                )
                procs.append(robot)
                line = await _line_with(robot, b"MCC port open")
                ports[name] = int(line.decode().rsplit(":", 1)[1])
                logs[name] = []
                drains.append(asyncio.create_task(_drain(robot.stderr, logs[name])))
                drains.append(asyncio.create_task(_drain(robot.stdout, logs[name])))
            for name in NAMES:
                await _rtk_pose(ports[name], keys)
            # The names in another order than the world's: robots are matched by where they stand.
            fleet = await _spawn(
                "fleet",
                "run",
                "--field",
                str(FIELD),
                "--width",
                "6",
                "--angle",
                "90",
                *(f"--robot={n}=127.0.0.1:{ports[n]}" for n in reversed(NAMES)),
                "--tls",
                str(keys),
                "--json",
                cwd=tmp_path,
            )
            procs.append(fleet)
            stdout, stderr = await asyncio.wait_for(fleet.communicate(), RUN_S)
            err = stderr.decode()

            def warnings() -> str:
                """What the world and the runtimes warned about (a failure's first clue)."""
                return "\n".join(
                    f"{who}: {line.decode().rstrip()}"
                    for who, lines in logs.items()
                    for line in lines
                    if b"WARNING" in line or b"ERROR" in line
                )[-4000:]

            assert fleet.returncode == 0, err[-4000:] + "\n" + warnings()
            report = json.loads(stdout)
            assert report["exit"] == 0 and "field done" in report["message"]
            per = {p["name"]: p for p in report["per_robot"]}
            assert set(per) == set(NAMES)
            # Every row once, every robot some of them; nobody down.
            assert sum(p["rows"] for p in per.values()) == report["rows"] == 3
            assert report["rows_done"] == 3
            assert all(p["rows"] >= 1 and p["finished"] and p["down"] is None for p in per.values())
            assert "driving 3 robots" in err and "rows 3/3" in err
            # The world's own account of the bodies, from the true poses.
            await _stop(world, signal.SIGTERM)
            assert world.returncode == 0
            rest = (await world.stdout.read()).decode() if world.stdout else ""
            m = re.search(r"min separation ([\d.]+) m, contacts (\d+)", rest)
            assert m is not None, rest
            assert int(m.group(2)) == 0
            assert float(m.group(1)) >= 2.5
            _assert_covered_in_truth(tmp_path / "truth", report)
        finally:
            for p in reversed(procs):
                await _stop(p)
            for d in drains:
                d.cancel()

    asyncio.run(run())


def _assert_covered_in_truth(logs: Path, report: dict[str, object]) -> None:
    """The field's coverage from the robots' true paths (the world's logs), accounted as
    `altar fleet sim` does: a sample works while its segment, over the route the robot was sent
    (`altar fleet run --json`), is a row or a headland pass."""
    from altar.field.coverage import Run, team_coverage
    from altar.field.plan import WORKING_KINDS, PlanRequest, plan_field
    from altar.fieldwork.files import load_local_field
    from altar.sim.metrics import score
    from altar.sim.trajectory import Trajectory
    from altar.vehicle.params import ROBUROC4

    local = load_local_field(FIELD)  # the scenario's frame: the field's first vertex
    plan = plan_field(local.polygon, PlanRequest(width_m=6.0, angle_deg=90.0), ROBUROC4)
    sent = {p["name"]: p for p in report["per_robot"]}  # type: ignore[attr-defined]
    runs = []
    for name in NAMES:
        tr = Trajectory.read_csv(logs / f"{name}.csv")
        pts = [local.frame.to_local(lat, lon) for lat, lon in sent[name]["route"]]
        kinds = sent[name]["kinds"]
        seg = score(tr, pts, 10_000.0).segment
        working = [k < len(kinds) and kinds[k] in WORKING_KINDS for k in seg]
        assert sum(working) > 100, name  # 10 s of work at least
        runs.append(Run(tr.t, tr.x, tr.y, tr.heading, working, tr.v, pts))
    cov = team_coverage(plan, runs, ROBUROC4)
    # 98.68 % in `altar fleet sim` on this field: the plan's own ceiling at 6 m.
    assert cov.figures["coverage_ratio"] >= 0.97, cov.figures
    assert cov.figures["outside_m2"] <= 0.5, cov.figures


def _main(*argv: str) -> tuple[int, str]:
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        rc = main(list(argv))
    return rc, err.getvalue().strip()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_bad_fleet_run_options_are_one_line_and_exit_2(tmp_path: Path) -> None:
    base = ["fleet", "run", "--field", str(FIELD), "--width", "6"]
    free = _free_port()  # nobody listens there
    cases = [
        ([*base, "--robot", "a=127.0.0.1:7310", "--robot", "a=127.0.0.1:7311"], "--robot a"),
        ([*base, "--robot", "a=127.0.0.1:7310", "--robot", "b=127.0.0.1:7310"], "two robots"),
        (["fleet", "run", "--field", str(tmp_path / "none.geojson"), "--width", "6",
          "--robot", "a=127.0.0.1:7310"], "none.geojson"),
        ([*base[:-1], "-3", "--robot", "a=127.0.0.1:7310"], "width"),
        ([*base, "--robot", "a=127.0.0.1:7310", "--tls", str(tmp_path)], "--tls"),
        ([*base, "--robot", f"a=127.0.0.1:{free}", "--timeout", "2"], "a: cannot connect"),
    ]  # fmt: skip
    for argv, text in cases:
        rc, err = _main(*argv)
        assert rc == 2 and len(err.splitlines()) <= 2 and text in err.splitlines()[-1], (argv, err)
    with pytest.raises(SystemExit) as e:
        _main(*base, "--robot", "a:7310")
    assert e.value.code == 2


def test_altar_world_tells_fleet_and_single_scenarios_apart(tmp_path: Path) -> None:
    single = tmp_path / "one.toml"
    single.write_text("waypoints = [[0.0, 0.0], [30.0, 0.0]]\n", encoding="utf-8")
    bad = tmp_path / "bad.toml"
    bad.write_text(
        SCENARIO.read_text(encoding="utf-8")
        .replace("robots = 3", "robots = 3\nspeed = 2")
        .replace("field_36x30.geojson", str(FIELD)),
        encoding="utf-8",
    )
    cases = [
        (["--scenario", str(SCENARIO), "--robot-toml", str(tmp_path / "o.toml")],
         "--robot-toml-dir"),
        (["--scenario", str(SCENARIO)], "--robot-toml-dir DIR is required"),
        (["--scenario", str(single), "--robot-toml-dir", str(tmp_path / "d")], "fleet scenarios"),
        (["--scenario", str(single)], "--robot-toml OUT.toml is required"),
        (["--scenario", str(bad), "--robot-toml-dir", str(tmp_path / "d")], "fleet.speed"),
    ]  # fmt: skip
    for argv, text in cases:
        rc, err = _main("world", *argv)
        assert rc == 2 and len(err.splitlines()) == 1 and text in err, (argv, err)
    assert not (tmp_path / "d").exists() and not (tmp_path / "o.toml").exists()
