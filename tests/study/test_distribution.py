"""Distribution files: the value forms, strict keys, errors naming the key."""

from __future__ import annotations

import numpy as np
import pytest

from altar.study.distribution import (
    Array,
    Choice,
    DistributionError,
    Integers,
    Literal,
    Table,
    Uniform,
    parse_distribution,
    sample,
)

ROUTE = {"segments": 1, "length_m": 10.0, "turn_deg": 90.0}


def _parse(**tables: object):
    return parse_distribution({"route": ROUTE, **tables}, "t", "t.toml")


def test_value_forms_parse_nested():
    d = _parse(
        sensors={
            "gps_noise_m": {"uniform": [0.0, 0.01]},
            "gps_antenna_m": [{"uniform": [-1, 1]}, 0.3],
            "gps_clock_offset_s": {"choice": [0.0, {"uniform": [-3.0, 3.0]}]},
            "degauss": {"period_s": {"integers": [2, 4]}, "duration_s": 0.2},
        }
    )
    entries = dict(d.sensors.entries)
    assert entries["gps_noise_m"] == Uniform(0.0, 0.01)
    assert entries["gps_antenna_m"] == Array((Uniform(-1.0, 1.0), Literal(0.3)))
    assert entries["gps_clock_offset_s"] == Choice((Literal(0.0), Uniform(-3.0, 3.0)))
    assert entries["degauss"] == Table((("period_s", Integers(2, 4)), ("duration_s", Literal(0.2))))


def test_sample_integers_include_both_ends_and_choice_draws_nested_values():
    rng = np.random.default_rng(0)
    ints = {sample(Integers(1, 4), rng) for _ in range(400)}
    assert ints == {1, 2, 3, 4}
    nested = Choice((Literal("a"), Uniform(10.0, 11.0)))
    got = [sample(nested, rng) for _ in range(400)]
    assert "a" in got
    assert all(g == "a" or 10.0 <= g <= 11.0 for g in got)
    assert any(isinstance(g, float) for g in got)


@pytest.mark.parametrize(
    ("tables", "key"),
    [
        ({"routes": {}}, "routes"),
        ({"start": {"lateral": 1.0}}, "start.lateral"),
        ({"mud": {"probability": 0.5, "half_size_m": 1.0}}, "mud.yaw_slip"),
        ({"errors": {"wheel": 1.3}}, "errors.wheel"),
        ({"scenario": {"controller": "stanley"}}, "scenario.controller"),
        ({"sensors": {"gps_noise_m": {"uniform": [0.02, 0.01]}}}, "sensors.gps_noise_m.uniform"),
        ({"sensors": {"gps_noise_m": {"uniform": [0.0]}}}, "sensors.gps_noise_m.uniform"),
        ({"sensors": {"x": {"integers": [1.5, 3]}}}, "sensors.x.integers"),
        ({"sensors": {"x": {"choice": []}}}, "sensors.x.choice"),
        ({"sensors": {"x": {"uniform": [0, 1], "choice": [1]}}}, "sensors.x"),
        ({"sensors": {"x": [1, {"choice": "ab"}]}}, "sensors.x[1].choice"),
        ({"sensors": 3}, "sensors"),
    ],
)
def test_bad_distributions_name_the_key(tables, key):
    with pytest.raises(DistributionError) as e:
        _parse(**tables)
    assert e.value.key == key
    assert str(e.value).startswith(f"t.toml: {key}: ")


def test_route_is_required_with_its_keys():
    with pytest.raises(DistributionError, match=r"route: missing"):
        parse_distribution({}, "t", "t.toml")
    with pytest.raises(DistributionError, match=r"route\.turn_deg: missing"):
        parse_distribution({"route": {"segments": 1, "length_m": 5.0}}, "t", "t.toml")


def test_the_public_distribution_is_the_packaged_one() -> None:
    from importlib import resources
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    ref = resources.files("altar.study").joinpath("distributions", "study-field.toml")
    assert (root / "scenarios" / "study-field.toml").read_text() == ref.read_text()
