"""`altar bench controllers`: the table and the plots."""

from __future__ import annotations

from pathlib import Path

import pytest

from altar.cli import main

ROOT = Path(__file__).resolve().parents[2]


def test_bench_controllers_table_and_plots(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    scenario = ROOT / "scenarios" / "acceptance-test2.toml"
    assert main(["bench", "controllers", "--scenario", str(scenario), "--plot", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    for label in ("helmsman", "pure_pursuit", "stanley", "rpp", "default-raw", "default"):
        assert f"| {label} " in out
    assert "× helmsman" in out
    assert (tmp_path / "acceptance-test2.png").stat().st_size > 1000


def test_bench_bad_scenario(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\nwaypoints = [[0, 0], [1, 0]]\ntypo = 1\n')
    assert main(["bench", "controllers", "--scenario", str(bad)]) == 2
    assert "typo" in capsys.readouterr().err
