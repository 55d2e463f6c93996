"""`[faults]` in a scenario: parsed strictly (errors name faults.<device>[i].<key>), and applied
by `altar sim` at measurement level only (silences, the base's feedback lost); the byte-level
kinds are refused there with one clear line."""

from __future__ import annotations

import math
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from altar.cli import main
from altar.control.failsafe import StopReason
from altar.sim.faults import KINDS, Fault, FaultError, Faults, parse_faults
from altar.sim.run import simulate
from altar.sim.scenario import ScenarioError, parse_scenario

BASE: dict[str, Any] = {
    "origin": {"lat": 57.0147, "lon": 9.986},
    "waypoints": [[0.0, 0.0], [200.0, 0.0]],
    "controller": "default",
    "duration_limit_s": 40.0,
}


def _scenario(faults: Any) -> Any:
    return parse_scenario({**BASE, "faults": faults}, "s.toml")


def test_every_kind_parses_with_its_keys() -> None:
    f = parse_faults(
        {
            "gps": [{"kind": k, "at_s": 1, "for_s": 2} for k in KINDS["gps"]],
            "compass": [{"kind": "garbage", "at_s": 3.5, "for_s": 0.5}],
            "base": [
                {"kind": "loss", "at_s": 0, "for_s": 1, "pct": 30, "direction": "to_base"},
                {"kind": "delay", "at_s": 0, "for_s": 1, "delay_s": 0.2},
                {"kind": "duplicate", "at_s": 0, "for_s": 1, "pct": 5},
                {"kind": "reorder", "at_s": 0, "for_s": 1, "pct": 100},
                {"kind": "reboot", "at_s": 10, "for_s": 3},
            ],
        }
    )
    assert [x.kind for x in f.gps] == ["unplug", "silence", "garbage", "float"]
    assert f.base[0] == Fault("base", "loss", 0.0, 1.0, 30.0, 0.0, "to_base", 0)
    assert f.base[1].delay_s == 0.2 and f.base[1].direction == "both"
    assert f.base[4].end_s == 13.0 and f.base[4].active(12.99) and not f.base[4].active(13.0)
    assert len(f.all) == 10 and f
    assert not Faults()
    assert f.active("gps", "float", 2.0) == (f.gps[3],)


@pytest.mark.parametrize(
    ("faults", "key", "problem"),
    [
        ({"wifi": []}, "faults.wifi", "unknown device"),
        ({"gps": {"kind": "silence"}}, "faults.gps", "list of tables"),
        ({"gps": [{"kind": "melt", "at_s": 1, "for_s": 1}]}, "faults.gps[0].kind", "unplug"),
        ({"compass": [{"kind": "float", "at_s": 1, "for_s": 1}]}, "faults.compass[0].kind", ""),
        ({"gps": [{"kind": "silence", "for_s": 1}]}, "faults.gps[0].at_s", "missing"),
        ({"gps": [{"kind": "silence", "at_s": 1}]}, "faults.gps[0].for_s", "missing"),
        ({"gps": [{"kind": "silence", "at_s": -1, "for_s": 1}]}, "faults.gps[0].at_s", "≥ 0"),
        ({"gps": [{"kind": "silence", "at_s": 1, "for_s": 0}]}, "faults.gps[0].for_s", "> 0"),
        ({"gps": [{"kind": "silence", "at_s": 1, "for_s": 1, "pct": 3}]}, "faults.gps[0].pct", ""),
        (
            {"gps": [{"kind": "silence", "at_s": 1, "for_s": 1, "when": 3}]},
            "faults.gps[0].when",
            "",
        ),
        ({"base": [{"kind": "loss", "at_s": 1, "for_s": 1}]}, "faults.base[0].pct", "missing"),
        (
            {"base": [{"kind": "loss", "at_s": 1, "for_s": 1, "pct": 130}]},
            "faults.base[0].pct",
            "(0, 100]",
        ),
        (
            {"base": [{"kind": "delay", "at_s": 1, "for_s": 1, "delay_s": "1s"}]},
            "faults.base[0].delay_s",
            "number",
        ),
        (
            {"base": [{"kind": "reorder", "at_s": 1, "for_s": 1, "pct": 1, "direction": "up"}]},
            "faults.base[0].direction",
            "both",
        ),
        (
            {"base": [{"kind": "reboot", "at_s": 1, "for_s": 1, "direction": "both"}]},
            "faults.base[0].direction",
            "no meaning",
        ),
        ({"base": [{"kind": "reboot", "at_s": True, "for_s": 1}]}, "faults.base[0].at_s", ""),
        (
            {"gps": [{"kind": "silence", "at_s": 1, "for_s": 2, "every_s": 2}]},
            "faults.gps[0].every_s",
            "> for_s",
        ),
    ],
)
def test_bad_faults_name_the_key(faults: Any, key: str, problem: str) -> None:
    with pytest.raises(ScenarioError) as e:
        _scenario(faults)
    assert e.value.key == key
    assert problem in e.value.problem
    assert str(e.value).startswith(f"s.toml: {key}: ")


entries = st.dictionaries(
    st.sampled_from(["kind", "at_s", "for_s", "pct", "delay_s", "direction", "x"]),
    st.one_of(
        st.sampled_from([*KINDS["base"], *KINDS["gps"], "both", "to_base"]),
        st.floats(allow_nan=True, allow_infinity=True),
        st.integers(-5, 200),
        st.booleans(),
        st.none(),
    ),
    max_size=6,
)


@settings(max_examples=200, deadline=None)
@given(
    st.dictionaries(st.sampled_from(["gps", "compass", "base", "x"]), st.lists(entries, max_size=3))
)
def test_any_faults_table_parses_or_names_its_bad_key(data: dict[str, Any]) -> None:
    try:
        f = parse_faults(data)
    except FaultError as e:
        assert e.key.startswith("faults")
        return
    for x in f.all:
        assert math.isfinite(x.at_s) and x.for_s > 0 and x.kind in KINDS[x.device]


def test_a_periodic_fault_comes_back_every_period() -> None:
    (f,) = parse_faults(
        {"compass": [{"kind": "silence", "at_s": 10, "for_s": 1, "every_s": 5}]}
    ).compass
    on = [t for t in (9.9, 10.0, 10.9, 11.0, 14.9, 15.0, 15.99, 16.0, 1000.5) if f.active(t)]
    assert on == [10.0, 10.9, 15.0, 15.99, 1000.5]
    assert "every 5 s" in f.describe()


def test_altar_sim_applies_a_gps_silence_and_stops_after_the_bridge() -> None:
    sc = _scenario({"gps": [{"kind": "silence", "at_s": 10.0, "for_s": 20.0}]})
    r = simulate(sc)
    assert r.stop_reason == StopReason.GPS_LOST
    t_stop = next(t for t, m in zip(r.trajectory.t, r.trajectory.mode, strict=True) if m != 1)
    assert 11.9 <= t_stop <= 12.2  # the 2 s dead-reckoning bridge


def test_altar_sim_applies_compass_silence_and_base_feedback_lost() -> None:
    r = simulate(_scenario({"compass": [{"kind": "silence", "at_s": 8.0, "for_s": 5.0}]}))
    assert r.stop_reason == StopReason.HEADING_LOST
    lost = {"kind": "loss", "at_s": 8.0, "for_s": 5.0, "pct": 100, "direction": "from_base"}
    r = simulate(_scenario({"base": [lost]}))
    assert r.stop_reason == StopReason.VEHICLE_LINK_LOST


@pytest.mark.parametrize(
    ("table", "key"),
    [
        ('[[faults.gps]]\nkind = "unplug"\nat_s = 1\nfor_s = 1\n', "faults.gps[0].kind"),
        ('[[faults.compass]]\nkind = "garbage"\nat_s = 1\nfor_s = 1\n', "faults.compass[0]"),
        ('[[faults.base]]\nkind = "loss"\nat_s = 1\nfor_s = 1\npct = 30\n', "faults.base[0]"),
        ('[[faults.base]]\nkind = "reboot"\nat_s = 1\nfor_s = 1\n', "faults.base[0]"),
    ],
)
def test_altar_sim_refuses_byte_level_faults_in_one_line(tmp_path, capsys, table, key) -> None:  # type: ignore[no-untyped-def]
    path = tmp_path / "s.toml"
    path.write_text(
        "origin = { lat = 57.0147, lon = 9.986 }\nwaypoints = [[0, 0], [10, 0]]\n" + table,
        encoding="utf-8",
    )
    log = tmp_path / "log.csv"
    assert main(["sim", "--scenario", str(path), "--log", str(log)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert key in err and "byte-level" in err and "altar world" in err
    assert not log.exists()  # nothing half-done
