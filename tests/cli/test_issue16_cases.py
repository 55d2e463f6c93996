"""The bad inputs issue 16 lists, one by one: each a short message and a non-zero exit."""

from __future__ import annotations

import argparse
import asyncio
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from altar.cli import main
from altar.geo import GeoError, UtmZone


def _fails(argv: list[str], capsys: pytest.CaptureFixture[str], code: int = 2) -> str:
    """Run `altar ARGV`; assert exit `code` and a short stderr without traceback; return it."""
    try:
        got = main(argv)
    except SystemExit as e:
        got = e.code  # type: ignore[assignment]
    err = capsys.readouterr().err
    assert got == code, err
    assert "Traceback" not in err and 1 <= len(err.strip().splitlines()) <= 4, err
    return err


@pytest.mark.parametrize("port", ["99999", "-1", "0", "65536", "http"])
def test_mcc_port_out_of_range(port: str, capsys: pytest.CaptureFixture[str]) -> None:
    err = _fails(["mcc", "--port", port, "mode", "get"], capsys)
    assert f"--port: '{port}' is not a port number (1..65535)" in err


@pytest.mark.parametrize("timeout", ["0", "-1", "nan", "inf"])
def test_mcc_timeout_must_be_positive(timeout: str, capsys: pytest.CaptureFixture[str]) -> None:
    err = _fails(["mcc", "--timeout", timeout, "mode", "get"], capsys)
    assert f"--timeout: '{timeout}' is not a number of seconds > 0" in err


def test_mcc_connect_timeout_says_what_timed_out(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    from altar.client import MccClient

    async def never(*args: Any, **kwargs: Any) -> Any:
        raise TimeoutError  # what asyncio.wait_for raises: an empty message

    monkeypatch.setattr(MccClient, "connect", never)
    err = _fails(["mcc", "--timeout", "0.5", "mode", "get"], capsys)
    assert "no connection within --timeout 0.5 s" in err


def test_geo_to_latlon_outside_the_grid(capsys: pytest.CaptureFixture[str]) -> None:
    err = _fails(
        ["geo", "to-latlon", "--zone", "32", "--hemisphere", "N", "5e9", "6000000"], capsys
    )
    assert "'5e9' is not in [0, 1000000] (UTM easting, m)" in err
    assert capsys.readouterr().out == ""


def test_geo_core_refuses_what_proj_turns_into_infinity() -> None:
    with pytest.raises(GeoError, match="outside zone 32N's grid"):
        UtmZone.of(32, "N").to_latlon(5e9, 6e6)


def test_demo_web_bad_scenario_exits_before_starting_anything(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    bad = tmp_path / "BAD.toml"
    bad.write_text("waypoints = [[0, 0]\n", encoding="utf-8")

    async def started(*args: Any, **kwargs: Any) -> Any:
        raise AssertionError("a process was started")

    monkeypatch.setattr(asyncio, "create_subprocess_exec", started)
    err = _fails(["demo-web", "--scenario", str(bad)], capsys)
    assert str(bad) in err and "TOML" in err
    assert _fails(["demo-web", "--fake", "--scenario", str(bad)], capsys)


def test_demo_web_never_swaps_a_scenario_for_the_fake_robot(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from altar.cli import demo_web_cmd

    tried: list[str] = []

    async def no_start(kind: str, args: argparse.Namespace) -> None:
        tried.append(kind)

    monkeypatch.setattr(demo_web_cmd, "_start_robot", no_start)
    args = argparse.Namespace(fake=False, scenario="x.toml", time_scale=1.0)
    assert asyncio.run(demo_web_cmd._demo(args, ("127.0.0.1", 0))) == 1
    assert tried == ["robot"]
    tried.clear()
    args.scenario = None  # no scenario asked for: the in-memory robot may stand in
    assert asyncio.run(demo_web_cmd._demo(args, ("127.0.0.1", 0))) == 1
    assert tried == ["robot", "serve-fake"]


def test_nmea_decode_into_a_closed_pipe(tmp_path: Path) -> None:
    """`altar nmea decode FILE | head -1`: no "cannot read FILE", no traceback, exit 1."""
    line = b"$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*47\n"
    src = tmp_path / "gga.nmea"
    src.write_bytes(line * 20_000)  # far more than a pipe buffer
    proc = subprocess.Popen(
        [sys.executable, "-m", "altar.cli", "nmea", "decode", str(src)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    assert proc.stdout is not None and proc.stderr is not None
    first = proc.stdout.readline()
    proc.stdout.close()  # what `head -1` does
    err = proc.stderr.read().decode()
    assert proc.wait(60) == 1
    assert first.startswith(b'{"type": "GGA"')
    assert err == ""


def test_a_closed_stdout_ends_any_command_quietly(monkeypatch: pytest.MonkeyPatch) -> None:
    class Closed:
        def write(self, text: str) -> int:
            raise BrokenPipeError(32, "Broken pipe")

        def flush(self) -> None:
            raise BrokenPipeError(32, "Broken pipe")

    monkeypatch.setattr(sys, "stdout", Closed())
    assert main(["geo", "to-utm", "57.0147", "9.986"]) == 1


def test_nmea_decode_still_names_an_unreadable_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    err = _fails(["nmea", "decode", str(tmp_path / "missing.nmea")], capsys, code=1)
    assert "cannot read" in err and "missing.nmea" in err


def test_usage_errors_are_one_line_and_a_pointer_to_help(
    capsys: pytest.CaptureFixture[str],
) -> None:
    err = _fails(["robot", "--time-scale", "fast"], capsys)
    assert err.splitlines() == [
        "altar robot: argument --time-scale: invalid float value: 'fast'",
        "(`altar robot --help` lists the options)",
    ]


def test_field_plan_narrow_width_is_an_error_not_an_empty_message(
    capsys: pytest.CaptureFixture[str],
) -> None:
    strip = Path(__file__).parents[1] / "field" / "data" / "strip.geojson"
    err = _fails(["field", "plan", str(strip), "--width", "1e-9"], capsys)
    assert "width 1e-09 m: the turns need" in err and "headland passes" in err


def test_row_order_of_a_huge_skip_does_not_recurse_past_the_limit() -> None:
    """A width far below the turning circle makes skip:K with K in the thousands (found by
    `altar field plan --width 0.001`: a RecursionError)."""
    from altar.field.order import min_jump, row_order

    order = row_order(5000, "skip", 1500)
    assert order is not None and sorted(order) == list(range(5000))
    assert min_jump(order) >= 1500


def test_a_binary_file_as_trajectory_log_is_named(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    binary = tmp_path / "run.mcap"
    binary.write_bytes(b"\x89MCAP0\r\n" + bytes(range(256)))
    err = _fails(["sim", "--score-log", str(binary)], capsys)
    assert f"{binary}: not a trajectory CSV (not ASCII text)" in err


def test_robot_config_refuses_max_xte_abort_and_names_the_toml_key(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # With --config the abort distance is robot.toml's; the flag is refused, not ignored.
    cfg = tmp_path / "robot.toml"
    cfg.write_text("")
    err = _fails(["robot", "--config", str(cfg), "--max-xte-abort", "2"], capsys)
    assert "--max-xte-abort" in err and "[controller] max_xte_abort_m" in err
