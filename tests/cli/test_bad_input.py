"""Every `altar` subcommand, given invalid arguments only, exits non-zero with a short message.

The commands are discovered from the argparse tree (`altar.cli.build_parser`), so a subcommand
added later is covered without touching this file. Each example builds an argv in which every
argument given is invalid by construction (an unknown option, a flag with a value, a bad choice,
a number that is NaN, infinite, out of its declared bounds or not a number, a directory where a
file goes, a file where a directory goes, a malformed HOST:PORT or LAT,LON, …), runs `main()`
in-process and checks: exit status 1 or 2 (2 for argparse's usage errors), 1 to 4 lines on
stderr, no traceback, and that nothing real started. The last part is the net that keeps the
test short and safe: binding or connecting a socket, starting a process, opening a pty or
starting a simulation raises `WouldRun`, which fails the example (a command must reject a bad
value before it does any of those).

Two tests: one per command with a few invalid arguments drawn at random, and one per argument
alone (with valid companions for the required arguments of the commands listed in VALID), so
that a check which another bad value happens to trip first cannot hide a missing one.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import re
import socket
import subprocess
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from altar.cli import build_parser, main
from altar.cli.argtypes import any_float

MAX_STDERR_LINES = 4


class WouldRun(BaseException):
    """A command went on to real work (network, processes, ptys, a simulation)."""


# --------------------------------------------------------------------------- the argparse tree


def _walk(
    parser: argparse.ArgumentParser, path: tuple[str, ...]
) -> Iterator[tuple[tuple[str, ...], list[argparse.ArgumentParser]]]:
    """(command path, the parsers along it) for every parser of the tree."""
    yield path, [parser]
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                for sub_path, chain in _walk(sub, (*path, name)):
                    yield sub_path, [parser, *chain]


_PARSER = build_parser()
COMMANDS = dict(_walk(_PARSER, ()))  # () is `altar` itself


def _subcommands(parser: argparse.ArgumentParser) -> dict[str, Any]:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    return {}


# --------------------------------------------------------------------------- invalid values

_NEGATIVE_NUMBER = re.compile(r"^-\d+$|^-\d*\.\d+$")  # argparse takes these as values

JUNK = st.text(
    alphabet=st.characters(codec="utf-8", exclude_categories=("Cs", "Cc")), min_size=1, max_size=12
).filter(lambda s: not s.startswith("-") and not _is_number(s))


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _numeric_kind(action: argparse.Action) -> str | None:
    """ "int" or "float" if the action's type turns "1" into a number, else None."""
    conv = action.type
    if conv is None or conv in (str, Path) or not callable(conv):
        return None
    try:
        one = conv("1")
    except (ValueError, TypeError, argparse.ArgumentTypeError):
        one = None
    if one is None:
        try:
            one = conv("0.5")
        except (ValueError, TypeError, argparse.ArgumentTypeError):
            return None
    if isinstance(one, bool) or not isinstance(one, int | float):
        return None
    try:
        conv("0.5")
    except (ValueError, TypeError, argparse.ArgumentTypeError):
        return "int"
    return "float"


def _bad_numbers(action: argparse.Action, kind: str) -> st.SearchStrategy[str]:
    bad: list[st.SearchStrategy[str]] = [JUNK]
    if kind == "float":
        bad.append(st.sampled_from(["nan", "inf", "-inf", "1e999", "-1e999", "NaN"]))
    else:
        bad.append(st.sampled_from(["1.5", "-1", "1e3", "0x10", "nan"]))
        bad.append(st.integers(max_value=-1).map(str))
    bounds = getattr(action.type, "bounds", None)
    if bounds is not None:
        lo, hi = bounds
        step = 1 if kind == "int" else 1e-6 * max(1.0, abs(lo), abs(hi))
        below = st.floats(max_value=lo - step, allow_nan=False, allow_infinity=False)
        above = st.floats(min_value=hi + step, allow_nan=False, allow_infinity=False)
        if kind == "int":
            below = st.integers(max_value=int(lo) - 1)
            above = st.integers(min_value=int(hi) + 1)
        bad += [below.map(repr), above.map(repr)]
    return st.one_of(bad)


_BAD_HOSTPORT = st.sampled_from(
    ["nohost", "h:99999", "h:-1", "h:", ":7310", "h:x", "127.0.0.1:65536", "[::1]"]
)
_BAD_LATLON = st.sampled_from(["x,y", "91,0", "0,181", "nan,0", "0,inf", "1", "1,2,3", ","])

#: Text options whose invalid values are known, by destination.
_BAD_TEXT: dict[str, st.SearchStrategy[str]] = {
    "controller": st.sampled_from(["no-such-law", "PURE PURSUIT", "x"]),
    "ohpr_fields": st.sampled_from(["nosuchfield", "heading,heading", ",", "mx,,my"]),
    "pattern": st.sampled_from(["zigzag", "skip:0", "skip:x", "skip:-2"]),
    "angle": st.sampled_from(["north", "nan", "inf", "-inf"]),
    "dask": st.sampled_from(["nowhere", "localhost:8786"]),
    "mavlink": st.sampled_from(["bogus", "udpin:h:99999", "tcpin:", "udpout:h:x"]),
    "ntrip": st.sampled_from(["caster", "caster:2101", "caster/MOUNT", "caster:99999/M"]),
    # HOST, :PORT and HOST:PORT are all valid there; a bad port is not.
    "foxglove": st.sampled_from(["h:99999", "h:-1", "h:x", "127.0.0.1:65536"]),
}
#: The same for one command's own arguments (whose meaning another command's may not share).
_BAD_TEXT_OF: dict[tuple[tuple[str, ...], str], st.SearchStrategy[str]] = {
    (("keys", "add-mcc"), "name"): st.sampled_from(["bad/name", "-x", "a b", "é" * 70]),
}


def _metavar(action: argparse.Action) -> str:
    m = action.metavar
    return m if isinstance(m, str) else ""


def _path_kind(action: argparse.Action) -> str | None:
    """ "file" where a file is read or written, "dir" where a directory is, else None."""
    meta, dest = _metavar(action), action.dest
    if meta == "DIR" or dest in ("plot", "state_dir", "dir", "tls", "out"):
        return "dir"
    if "FILE" in meta or meta.endswith((".csv", ".mcap", ".toml")):
        return "file"
    files = ("file", "capture", "field", "log", "config", "scenario", "calibration", "csv")
    if dest in files or dest.endswith(("_file", "_key", "_log")):
        return "file"
    return None


def _bad_value(
    action: argparse.Action, where: Path, path: tuple[str, ...]
) -> st.SearchStrategy[str] | None:
    """Values that are invalid for `action` of `altar PATH` whatever else is on the line;
    None: none known."""
    if action.choices is not None:
        return JUNK.filter(lambda s: s not in action.choices)  # type: ignore[operator]
    if action.type is any_float:
        # Sent to the robot as given, for its own answers (0x01, 0x03): only non-numbers are bad.
        return JUNK
    kind = _numeric_kind(action)
    if kind is not None:
        return _bad_numbers(action, kind)
    if (path, action.dest) in _BAD_TEXT_OF:
        return _BAD_TEXT_OF[(path, action.dest)]
    if action.dest in _BAD_TEXT:
        return _BAD_TEXT[action.dest]
    meta = _metavar(action)
    if meta == "HOST:PORT" or action.dest in ("listen", "robot"):
        return _BAD_HOSTPORT
    if meta == "LAT,LON":
        return _BAD_LATLON
    path = _path_kind(action)
    if path == "file":  # a directory can be neither read nor written as a file
        return st.just(str(where / "a-directory"))
    if path == "dir":  # nor can a regular file hold files
        return st.just(str(where / "a-file.txt"))
    return None


# --------------------------------------------------------------------------- argv generation


def _arguments(parser: argparse.ArgumentParser) -> list[argparse.Action]:
    return [
        a
        for a in parser._actions
        if not isinstance(a, argparse._HelpAction | argparse._SubParsersAction)
    ]


def _long_option(action: argparse.Action) -> str:
    longs = [o for o in action.option_strings if o.startswith("--")]
    return (longs or action.option_strings)[0]


def _testable(action: argparse.Action, where: Path, path: tuple[str, ...]) -> bool:
    """Whether an invalid value is known for `action` (flags: any value is one)."""
    return action.nargs == 0 or _bad_value(action, where, path) is not None


def _bad_option(
    draw: st.DrawFn, action: argparse.Action, where: Path, path: tuple[str, ...]
) -> str | None:
    opt = _long_option(action)
    if action.nargs == 0:
        return f"{opt}={draw(JUNK)}"  # a flag takes no value
    bad = _bad_value(action, where, path)
    return None if bad is None else f"{opt}={draw(bad)}"


def _bad_positional(
    draw: st.DrawFn, action: argparse.Action, where: Path, path: tuple[str, ...]
) -> str | None:
    bad = _bad_value(action, where, path)
    if bad is None:
        return None
    # A value starting with "-" would be read as an option, unless it looks like a number.
    return draw(bad.filter(lambda s: not s.startswith("-") or bool(_NEGATIVE_NUMBER.match(s))))


@st.composite
def bad_argv(
    draw: st.DrawFn, path: tuple[str, ...], where: Path, focus: argparse.Action | None = None
) -> list[str]:
    """argv for `altar PATH…` with only invalid arguments: `focus` (with its required companions)
    if given, else a few drawn at random, at least one of them certainly invalid."""
    chain = COMMANDS[path]
    argv: list[str] = []
    certain = False
    for i, parser in enumerate(chain):
        if i > 0:
            argv.append(path[i - 1])
        last = i == len(chain) - 1
        options: list[str] = []
        positionals: list[str] = []
        for action in _arguments(parser):
            good = VALID.get((path, action.dest)) if focus is not None else None
            if good is not None and action is not focus:
                # A valid companion, so that the focused value is the only thing wrong.
                value = good(where)
                if action.option_strings:
                    options.append(f"{_long_option(action)}={value}")
                else:
                    positionals.append(value)
                continue
            if action.option_strings:
                pick = action is focus or action.required
                if focus is None and not pick:
                    pick = draw(st.integers(0, 4)) == 0
                if not pick:
                    continue
                value = _bad_option(draw, action, where, path[:i])
                certain = certain or value is not None
                options.append(value if value is not None else f"{_long_option(action)}=x")
                continue
            value = _bad_positional(draw, action, where, path[:i])
            if value is None and action.nargs in ("?", "*"):
                continue  # optional, and nothing invalid known for it
            certain = certain or value is not None
            positionals.append(value if value is not None else "x")
        if last and (not certain or (focus is None and draw(st.integers(0, 9)) == 0)):
            # An option that does not exist (no prefix of a real one: argparse expands those).
            options.append(f"--no-such-option-{draw(st.integers(0, 999))}")
        argv += draw(st.permutations(options)) + positionals
        if last and focus is None and _subcommands(parser) and draw(st.booleans()):
            argv.append("no-such-command")
    return argv


def _const(text: str) -> Callable[[Path], str]:
    return lambda where: text


FIELD = Path(__file__).parents[1] / "field" / "data" / "strip.geojson"

#: Valid values of the arguments a command requires, where known (files made by `sandbox`), so
#: that the focused test reaches the checks behind them. A command without entries here is still
#: tested, with invalid companions.
VALID: dict[tuple[tuple[str, ...], str], Callable[[Path], str]] = {
    (("field", "plan"), "field"): _const(str(FIELD)),
    (("field", "plan"), "width"): _const("3"),
    (("field", "cover"), "field"): _const(str(FIELD)),
    (("field", "cover"), "width"): _const("3"),
    (("field", "cover"), "log"): lambda where: str(where / "trajectory.csv"),
    (("calibrate", "iron"), "capture"): lambda where: str(where / "turn.nmea"),
    (("mcc", "route", "send"), "file"): lambda where: str(where / "route.csv"),
    (("mcc", "log-position"), "file"): lambda where: str(where / "positions.csv"),
    (("mcc", "waypoint", "add"), "lat"): _const("57.0147"),
    (("mcc", "waypoint", "add"), "lon"): _const("9.986"),
    (("mcc", "drive"), "v"): _const("0"),
    (("mcc", "drive"), "w"): _const("0"),
    (("mcc", "mode", "set"), "mode"): _const("manual"),
    (("mcc", "subscribe"), "sensors"): _const("gps"),
    (("geo", "to-utm"), "lat"): _const("57.0147"),
    (("geo", "to-utm"), "lon"): _const("9.986"),
    (("geo", "to-latlon"), "zone"): _const("32"),
    (("geo", "to-latlon"), "hemisphere"): _const("N"),
    (("geo", "to-latlon"), "easting"): _const("559872"),
    (("geo", "to-latlon"), "northing"): _const("6319454"),
    (("dashboard",), "robot"): _const("127.0.0.1:7310"),
    (("keys", "add-mcc"), "name"): _const("laptop"),
    (("keys", "mavlink"), "file"): lambda where: str(where / "new-signing.key"),
}


def _focused() -> list[tuple[tuple[str, ...], argparse.Action]]:
    """(command path, argument) for every argument an invalid value is known for; an option of
    a parent command (`mcc --port`) is tried under its first leaf (`mcc abort`), where the
    command actually runs."""
    seen: set[int] = set()
    cases = []
    for path, chain in sorted(COMMANDS.items()):
        if _subcommands(chain[-1]):
            continue
        for parser in chain:
            for action in _arguments(parser):
                level = path[: chain.index(parser)]
                if id(action) not in seen and _testable(action, Path("/nonexistent"), level):
                    seen.add(id(action))
                    cases.append((path, action))
    return cases


FOCUSED = _focused()


def _focus_id(case: tuple[tuple[str, ...], argparse.Action]) -> str:
    path, action = case
    return " ".join(
        ["altar", *path, _long_option(action) if action.option_strings else action.dest]
    )


# --------------------------------------------------------------------------- the net


def _would_run(what: str) -> Callable[..., Any]:
    def refuse(*args: Any, **kwargs: Any) -> Any:
        raise WouldRun(what)

    return refuse


@pytest.fixture(scope="module")
def sandbox(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    """A working directory with a directory and a junk file in it, and the net in place."""
    where = tmp_path_factory.mktemp("bad-input")
    (where / "a-directory").mkdir()
    (where / "a-file.txt").write_bytes(b"\x00\xffnot what anyone expects\n")
    (where / "route.csv").write_text("lat,lon\n57.0147,9.986\n57.0148,9.986\n")
    (where / "trajectory.csv").write_text(
        "t,x,y,heading,v,omega,v_left,v_right,segment,mode\n"
        "0,0,0,0,0,0,0,0,0,2\n0.1,0.1,0,0,1,0,1,1,0,1\n"
    )
    from altar.sim.compass_emulator import Os5000Device, Os5000Params

    device = Os5000Device(Os5000Params())
    (where / "turn.nmea").write_bytes(b"".join(device.sentence(h * 2.0) for h in range(180)))
    import altar.cli
    import altar.mission.acceptance
    import altar.sim.compare
    import altar.sim.run
    import altar.study.runner

    with pytest.MonkeyPatch.context() as mp:
        mp.chdir(where)  # relative defaults (keys/, out/, calibration.toml) land here
        # One tree for every example: building it is most of an example's time (~25 ms), and
        # argparse keeps no state between parses.
        mp.setattr(altar.cli, "build_parser", lambda: _PARSER)
        mp.setattr(socket.socket, "bind", _would_run("bind a socket"))
        mp.setattr(socket.socket, "connect", _would_run("connect a socket"))
        mp.setattr(socket.socket, "connect_ex", _would_run("connect a socket"))
        mp.setattr(subprocess, "Popen", _would_run("start a process"))
        mp.setattr(os, "openpty", _would_run("open a pty"))
        mp.setattr(os, "fork", _would_run("fork a process"))
        mp.setattr(altar.sim.run, "simulate", _would_run("simulate"))
        mp.setattr(altar.sim.compare, "compare", _would_run("run the controller bench"))
        mp.setattr(altar.study.runner, "run_tasks", _would_run("run a study"))
        mp.setattr(altar.mission.acceptance, "run_acceptance", _would_run("run acceptance"))
        yield where


def run_cli(argv: list[str]) -> tuple[int, str, str]:
    """(exit status, stdout, stderr) of `altar ARGV` in-process, stdin empty."""
    out, err = io.StringIO(), io.StringIO()
    stdin = io.TextIOWrapper(io.BytesIO(b""))
    old_stdin = sys.stdin
    sys.stdin = stdin
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                code: int | str | None = main(argv)
            except SystemExit as e:
                code = e.code
    finally:
        sys.stdin = old_stdin
    status = code if isinstance(code, int) else (0 if code is None else 1)
    return status, out.getvalue(), err.getvalue()


def check_rejected(argv: list[str]) -> None:
    try:
        status, _, err = run_cli(argv)
    except WouldRun as e:
        pytest.fail(f"altar {' '.join(argv)}: went on to {e} with invalid arguments")
    lines = err.strip().splitlines()
    shown = f"altar {' '.join(argv)} → exit {status}, stderr:\n{err}"
    assert status in (1, 2), shown  # 2: usage, file or connection; 1: some commands' own
    if "lists the options)" in err:  # argparse's usage error
        assert status == 2, shown
    assert "Traceback" not in err, shown
    assert 1 <= len(lines) <= MAX_STDERR_LINES, shown


@pytest.mark.parametrize("path", sorted(COMMANDS), ids=lambda p: " ".join(["altar", *p]))
@settings(
    max_examples=20,
    # No wall-clock deadline (the project keeps timed assertions out of tests): the net above
    # makes every example short by construction, and max_examples bounds their number.
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(data=st.data())
def test_invalid_arguments_give_a_short_error(
    path: tuple[str, ...], sandbox: Path, data: st.DataObject
) -> None:
    check_rejected(data.draw(bad_argv(path, sandbox), label="argv"))


@pytest.mark.parametrize("case", FOCUSED, ids=_focus_id)
@settings(
    max_examples=6,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(data=st.data())
def test_each_invalid_value_is_rejected_alone(
    case: tuple[tuple[str, ...], argparse.Action], sandbox: Path, data: st.DataObject
) -> None:
    """One invalid argument (and the required ones) at a time: a check that another bad value
    happens to trip first cannot hide a missing one."""
    path, action = case
    check_rejected(data.draw(bad_argv(path, sandbox, action), label="argv"))


@pytest.mark.parametrize("path", sorted(COMMANDS), ids=lambda p: " ".join(["altar", *p]))
def test_every_command_has_help(path: tuple[str, ...]) -> None:
    status, out, err = run_cli([*path, "--help"])
    assert status == 0 and err == ""
    assert out.startswith("usage: altar") and len(out.splitlines()) >= 3


def test_every_command_is_reached() -> None:
    """The tree walk found the commands (a broken walk would make the test above vacuous)."""
    names = {p[0] for p in COMMANDS if p}
    assert {"mcc", "robot", "sim", "geo", "nmea", "keys"} <= names
    assert ("mcc", "waypoint", "add") in COMMANDS
    assert len(COMMANDS) >= 30
