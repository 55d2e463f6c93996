"""`altar study`: the same bytes whatever the backend, its files, its replays, its errors."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest
from distributed import LocalCluster

from altar.cli import main
from altar.study import runner
from altar.study.runner import BackendError, DaskBackend

# Short draws: a few metres each, so the backends can be compared quickly.
SHORT = """
[route]
segments = { integers = [1, 2] }
length_m = { uniform = [3.0, 5.0] }
turn_deg = { uniform = [30.0, 90.0] }
[start]
lateral_m = { uniform = [-0.3, 0.3] }
heading_offset_deg = { uniform = [-10.0, 10.0] }
[scenario]
duration_limit_s = 60
speed_scale = { choice = [1.0, 0.5] }
[sensors]
gps_noise_m = { uniform = [0.0, 0.01] }
gps_antenna_m = [{ uniform = [-0.5, 0.0] }, 0.0]
[mud]
probability = 0.5
half_size_m = 1.0
yaw_slip = 0.4
[errors]
antenna_m = [{ uniform = [-0.02, 0.02] }, 0.0]
"""
RUNS = "4"
LAWS = ["--controller", "default", "--controller", "helmsman"]


@pytest.fixture(scope="module")
def short(tmp_path_factory) -> Path:
    p = tmp_path_factory.mktemp("dist") / "short.toml"
    p.write_text(SHORT, encoding="utf-8")
    return p


def _study(dist: Path, *extra: str) -> list[str]:
    return ["study", "--distribution", str(dist), "--runs", RUNS, "--seed", "7", *LAWS, *extra]


@pytest.fixture(scope="module")
def outputs(short, tmp_path_factory) -> dict[str, Path]:
    """The same study with one job, two worker processes and a Dask LocalCluster."""
    out = {}
    root = tmp_path_factory.mktemp("studies")
    assert main(_study(short, "--jobs", "1", "--out", str(root / "jobs1"))) == 0
    out["jobs1"] = root / "jobs1"
    assert main(_study(short, "--jobs", "2", "--out", str(root / "jobs2"))) == 0
    out["jobs2"] = root / "jobs2"
    with LocalCluster(
        host="127.0.0.1",
        protocol="tcp://",
        n_workers=1,
        threads_per_worker=2,
        processes=False,
        dashboard_address="127.0.0.1:0",  # None still serves one, on a fixed port
    ) as cluster:
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        argv = _study(short, "--dask", cluster.scheduler_address, "--out", str(root / "dask"))
        assert main(argv) == 0
    out["dask"] = root / "dask"
    return out


def test_summary_and_runs_are_byte_identical_across_backends(outputs):
    for name in ("summary.json", "runs.csv"):
        texts = {k: (d / name).read_bytes() for k, d in outputs.items()}
        assert texts["jobs1"] == texts["jobs2"] == texts["dask"], name
    for a in sorted((outputs["jobs1"] / "scenarios").iterdir()):
        assert (outputs["dask"] / "scenarios" / a.name).read_bytes() == a.read_bytes()


def test_json_output_is_summary_json(short, outputs, capsys):
    capsys.readouterr()
    assert main(_study(short, "--jobs", "1", "--json")) == 0
    assert capsys.readouterr().out == (outputs["jobs1"] / "summary.json").read_text()


def test_output_files_and_their_structure(outputs, short):
    d = outputs["jobs1"]
    assert sorted(p.name for p in d.iterdir()) == [
        "cdf.png",
        "runs.csv",
        "scenarios",
        "summary.json",
    ]
    names = sorted(p.name for p in (d / "scenarios").iterdir())
    assert names == ["0000.toml", "0001.toml", "0002.toml", "0003.toml"]
    assert (d / "cdf.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    s = json.loads((d / "summary.json").read_text())
    assert s["runs"] == 4 and s["seed"] == 7 and s["distribution"] == str(short)
    assert list(s["controllers"]) == ["default", "helmsman"]
    for c in s["controllers"].values():
        for f in c["failing"]:
            assert (d / f["scenario"]).is_file()
        assert {"p50", "p90", "p99", "max"} == set(c["metrics"]["max_xte_m"])
    with (d / "runs.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [(r["run"], r["controller"]) for r in rows] == [
        (str(i), c) for i in range(4) for c in ("default", "helmsman")
    ]


def test_every_draw_replays_with_altar_sim(outputs, capsys):
    """runs.csv's columns are those of `altar sim --json`, with the very values it prints."""
    d = outputs["jobs1"]
    with (d / "runs.csv").open() as f:
        rows = list(csv.DictReader(f))
    for row in rows[:3]:
        capsys.readouterr()
        argv = ["sim", "--scenario", str(d / row["scenario"]), "--controller", row["controller"]]
        assert main([*argv, "--json"]) == 0
        sim = json.loads(capsys.readouterr().out)
        assert list(row)[3:] == list(sim)
        for key, value in sim.items():
            cell = row[key]
            if value is None:
                assert cell == "", key
            elif isinstance(value, bool):
                assert cell == str(value).lower(), key
            elif isinstance(value, int | float):
                assert float(cell) == value, key
            else:
                assert json.loads(cell) == value, key


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["--runs", "0"], "--runs 0: must be ≥ 1"),
        (["--seed", "-1"], "--seed -1: must be ≥ 0"),
        (["--jobs", "0"], "--jobs 0: must be ≥ 1"),
        (["--controller", "nope"], "unknown controller 'nope'"),
        (["--dask", "127.0.0.1:8786"], "--dask 127.0.0.1:8786: give the scheduler address"),
    ],
)
def test_bad_options_are_one_line_exit_2(short, argv, needle, capsys):
    assert main(["study", "--distribution", str(short), *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0]


@pytest.mark.parametrize(
    ("text", "key"),
    [
        (
            "[route]\nsegments = 1\nlength_m = 5.0\nturn_deg = 10\n[sensors]\ngps_nosie_m = 0.1\n",
            "sensors.gps_nosie_m: unknown key",
        ),
        (
            "[route]\nsegments = 1\nlength_m = { uniform = [5.0] }\nturn_deg = 10\n",
            "route.length_m.uniform: must be [low, high]",
        ),
        ("[route]\nsegments = 0\nlength_m = 5.0\nturn_deg = 10\n", "route.segments"),
        (
            "[route]\nsegments = 1\nlength_m = 5.0\nturn_deg = 10\n[vehicle]\n"
            "yaw_slip = { uniform = [0.5, 1.5] }\n",
            "vehicle.yaw_slip: must be in [0, 1)",
        ),
        ("[route]\nsegments = 1\nlength_m = 5.0\nturn_deg = 10\n[robots]\n", "robots: unknown"),
        (
            "[route]\nsegments = 1\nlength_m = 5.0\nturn_deg = 10\n[mud]\nprobability = 1.5\n"
            "half_size_m = 1.0\nyaw_slip = 0.5\n",
            "draw 0: mud.probability: must be in [0, 1], drew 1.5",
        ),
        ("[route\n", "not valid TOML"),
    ],
)
def test_bad_distributions_name_file_and_key_and_nothing_is_written(tmp_path, text, key, capsys):
    p = tmp_path / "bad.toml"
    p.write_text(text, encoding="utf-8")
    out = tmp_path / "out"
    assert main(["study", "--distribution", str(p), "--runs", "50", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(p) in err[0] and key in err[0], err
    assert not out.exists()


def test_missing_distribution_and_bad_out_dir(short, tmp_path, capsys):
    assert main(["study", "--distribution", str(tmp_path / "none.toml")]) == 2
    assert "cannot read the file" in capsys.readouterr().err
    (tmp_path / "file").write_text("x")
    assert main(["study", "--distribution", str(short), "--out", str(tmp_path / "file")]) == 2
    assert "is not a directory" in capsys.readouterr().err
    assert main(["study", "--distribution", str(short), "--out", str(tmp_path)]) == 2
    assert "is not empty" in capsys.readouterr().err


def test_unreachable_dask_scheduler_is_a_clear_error():
    with pytest.raises(BackendError, match=r"--dask tcp://127\.0\.0\.1:9: cannot connect"):
        DaskBackend("tcp://127.0.0.1:9", timeout_s=0.5)


def test_a_crashing_run_names_it_and_exits_1(short, monkeypatch, capsys):
    def boom(scenario, controller):
        raise RuntimeError("kaput")

    monkeypatch.setattr(runner, "evaluate", boom)  # in-process: --jobs 1
    argv = ["study", "--distribution", str(short), "--runs", "2", "--jobs", "1"]
    assert main(argv) == 1
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert "run 0 (default," in err and "draw 0" in err and "RuntimeError: kaput" in err


def test_help_explains(capsys):
    with pytest.raises(SystemExit):
        main(["study", "--help"])
    out = capsys.readouterr().out
    for word in ("--distribution", "--runs", "--seed", "--controller", "--jobs", "--dask"):
        assert word in out
