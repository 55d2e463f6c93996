"""`altar fleet sim`: a team in the simulator, its figures, logs, faults and errors."""

from __future__ import annotations

import contextlib
import io
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import shapely
from shapely.geometry import LineString, Point

from altar.cli import main
from altar.fleet.supervisor import _turn_deg
from altar.fleetwork.report import fleet_report, sent_path
from altar.fleetwork.run import FleetResult, simulate_fleet
from altar.fleetwork.scenario import load_fleet_scenario
from altar.sim.trajectory import Trajectory

DATA = Path(__file__).parent / "data"


def _run(*argv: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(list(argv))
    return rc, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def pair(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict[str, Any], Path]:
    d = tmp_path_factory.mktemp("fleet")
    rc, out, _ = _run(
        "fleet",
        "sim",
        "--scenario",
        str(DATA / "strip-fleet.toml"),
        "--json",
        "--log-dir",
        str(d / "logs"),
        "--plot",
        str(d / "plots"),
    )
    assert rc == 0
    return json.loads(out), d


def test_two_robots_cover_the_strip_apart_and_in_about_half_the_time(
    pair: tuple[dict[str, Any], Path],
) -> None:
    m, _ = pair
    assert set(m) == {"origin", "field", "fleet"}
    f, fl = m["field"], m["fleet"]
    assert f["coverage_ratio"] >= 0.995
    assert f["outside_m2"] <= 0.01
    assert fl["robots"] == 2 and fl["finished"] is True
    assert fl["contacts"] == 0
    assert fl["min_separation_m"] >= 2.5
    for key in ("time_s", "holds", "hold_time_s", "reassigned_rows", "per_robot"):
        assert key in fl
    assert [p["name"] for p in fl["per_robot"]] == ["r1", "r2"]
    assert sum(p["rows"] for p in fl["per_robot"]) == f["planned"]["rows"]
    assert all(
        set(p) >= {"name", "rows", "distance_m", "work_time_s", "finished"} for p in fl["per_robot"]
    )
    # Against one robot's planned field time (the estimate is within 15 % of a single run).
    one = f["planned"]["work_time_s"] + f["planned"]["turn_time_s"]
    assert fl["time_s"] <= 0.6 * one


def test_one_log_per_robot_with_the_working_column(pair: tuple[dict[str, Any], Path]) -> None:
    _, d = pair
    for name in ("r1", "r2"):
        log = d / "logs" / f"{name}.csv"
        assert log.read_text().splitlines()[0].endswith(",mode,working")
        tr = Trajectory.read_csv(log)
        assert tr.working is not None and any(tr.working)
    assert (d / "plots" / "coverage.png").stat().st_size > 10_000
    assert (d / "plots" / "paths.png").stat().st_size > 10_000


def _off_path_unclaimed_m(result: FleetResult) -> float:
    """How far any robot was off the route it was sent by more than margin_m, away from the
    corners its claims held a disc round (those the corner planner cannot drive): the
    separation's one assumption, under the real dynamics. Not counted: within 2.5 m of a corner
    turning more than 20° that the robot set off from standstill at (its join swings out there,
    unclaimed: docs/fleet.md, Known limits)."""
    sup = result.supervisor
    worst = 0.0
    for rr in result.runs:
        pts, _ = sent_path(result, rr.name)
        tr = rr.trajectory
        xs, ys = np.asarray(tr.x), np.asarray(tr.y)
        held = sup.robots[rr.name].disc_corners
        still = np.abs(np.asarray(tr.v)) < sup.params.standing_mps
        starts = [
            j
            for j in range(1, len(pts) - 1)
            if _turn_deg(pts, j) > 20.0
            and bool(np.any(still & (np.hypot(xs - pts[j][0], ys - pts[j][1]) < 0.5)))
        ]
        discs = shapely.union_all(
            [Point(pts[j]).buffer(reach - 0.01) for j, reach in held.items() if j < len(pts)]
            + [Point(pts[j]).buffer(2.5) for j in starts]
        )
        samples = shapely.points(xs, ys)
        off = shapely.distance(LineString(pts), samples)
        free = (off > sup.params.margin_m) & ~shapely.contains(discs, samples)
        if free.any():
            worst = max(worst, float(off[free].max()))
    return worst


def test_a_robot_stopped_mid_field_leaves_its_rows_to_the_others() -> None:
    res = simulate_fleet(load_fleet_scenario(DATA / "strip-fleet-fault.toml"))
    m, _ = fleet_report(res)
    fl = m["fleet"]
    r2 = next(p for p in fl["per_robot"] if p["name"] == "r2")
    assert r2["stopped"] == "safety_stop" and not r2["finished"]
    assert fl["reassigned_rows"] >= 1
    assert fl["finished"] is True and fl["contacts"] == 0
    assert fl["min_separation_m"] >= 2.5
    # On this small strip what is lost is the stopped robot's spot and a parked one's (work
    # within 3.8 m of a robot that will not move is left: the clearance and 0.3 m).
    assert m["field"]["coverage_ratio"] >= 0.96
    # Each robot kept within margin_m of its route, but where its claim held more.
    assert _off_path_unclaimed_m(res) == 0.0


@pytest.mark.parametrize(
    ("patch", "key"),
    [
        ({"fleet": {"robots": 0}}, "fleet.robots"),
        ({"fleet": {"robots": 2, "speed": 1}}, "fleet.speed"),
        (
            {
                "fleet": {"robots": 2},
                "faults": {"robot": [{"robot": "zz", "kind": "stop", "at_s": 1}]},
            },
            "faults.robot[0].robot",
        ),
        (
            {
                "fleet": {"robots": 2},
                "faults": {"base": [{"robot": "r1", "kind": "loss", "at_s": 1}]},
            },
            "faults.base",
        ),
        ({"robots": [{"name": "a"}, {"name": "a"}]}, "robots"),
        ({"robots": [{"name": "a", "start": {"x": 1}}]}, "robots[0].start"),
    ],
)
def test_bad_fleet_scenarios_are_one_line_naming_the_key(
    tmp_path: Path, patch: dict[str, Any], key: str
) -> None:
    import tomllib

    base = tomllib.loads((DATA / "strip-fleet.toml").read_text())
    base.pop("fleet")
    base["field"]["file"] = str((DATA / "../../field/data/strip.geojson").resolve())
    base.update(patch)
    f = tmp_path / "bad.toml"
    f.write_text(_toml(base))
    rc, out, err = _run("fleet", "sim", "--scenario", str(f), "--json")
    assert rc == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and f": {key}:" in err


def test_fleet_without_subcommand_prints_help() -> None:
    rc, out, _ = _run("fleet")
    assert rc == 2 and "sim" in out


def _toml(d: dict[str, Any], prefix: str = "") -> str:
    """Just enough TOML for these tests (tables, lists of tables, scalars, inline tables)."""

    def val(v: Any) -> str:
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, dict):
            return "{ " + ", ".join(f"{k} = {val(x)}" for k, x in v.items()) + " }"
        if isinstance(v, list):
            return "[" + ", ".join(val(x) for x in v) + "]"
        return repr(v)

    lines = [
        f"{k} = {val(v)}"
        for k, v in d.items()
        if not isinstance(v, dict) and not (isinstance(v, list) and v and isinstance(v[0], dict))
    ]
    for k, v in d.items():
        if isinstance(v, dict):
            name = f"{prefix}{k}"
            inner = {
                a: b
                for a, b in v.items()
                if not (isinstance(b, list) and b and isinstance(b[0], dict))
            }
            lines.append(f"[{name}]")
            lines += [f"{a} = {val(b)}" for a, b in inner.items()]
            for a, b in v.items():
                if isinstance(b, list) and b and isinstance(b[0], dict):
                    for item in b:
                        lines.append(f"[[{name}.{a}]]")
                        lines += [f"{x} = {val(y)}" for x, y in item.items()]
        elif isinstance(v, list) and v and isinstance(v[0], dict):
            for item in v:
                lines.append(f"[[{prefix}{k}]]")
                lines += [f"{x} = {val(y)}" for x, y in item.items()]
    return "\n".join(lines) + "\n"


def test_robot_aimed_faults_are_parsed_with_their_robot() -> None:
    import tomllib

    from altar.fleetwork.scenario import parse_fleet_scenario

    data = tomllib.loads((DATA / "strip-fleet.toml").read_text())
    data["field"]["file"] = str((DATA / "../../field/data/strip.geojson").resolve())
    data["faults"] = {
        "robot": [{"robot": "r2", "kind": "stop", "at_s": 30.0}],
        "gps": [{"robot": "r1", "kind": "silence", "at_s": 10.0, "for_s": 2.0}],
    }
    fs = parse_fleet_scenario(data, "<test>")
    stop, silence = sorted(fs.faults, key=lambda f: f.device, reverse=True)
    assert (stop.robot, stop.kind, stop.at_s, stop.for_s) == ("r2", "stop", 30.0, math.inf)
    assert (silence.robot, silence.device, silence.active(11.0), silence.active(12.5)) == (
        "r1",
        "gps",
        True,
        False,
    )
    # Each robot its own seed, so the robots' sensor noises differ.
    a, b = (fs.scenario_for(k, fs.base.start) for k in range(2))
    assert b.seed == a.seed + 1
