"""Recorded values come back exactly: every float64, non-finite ones, dataclasses by field."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field

from hypothesis import given
from hypothesis import strategies as st

from altar.control.chain import ChainParams
from altar.control.failsafe import FailsafeParams
from altar.estimation.fusion import FusionParams
from altar.estimation.measurements import PositionMeasurement
from altar.recorder.codec import bits, build, dumps, from_bits, loads, plain


@given(st.floats(allow_nan=False))
def test_every_float_survives_json_exactly(x):
    back = build(PositionMeasurement, loads(dumps(PositionMeasurement(x, x, -x, 0.0, x))))
    assert bits(back.t_s) == bits(x) and bits(back.y_m) == bits(-x)


@given(st.floats())
def test_bit_patterns_round_trip(x):
    assert bits(from_bits(bits(x))) == bits(x)


def test_non_finite_floats_are_strict_json_strings():
    text = dumps({"a": math.inf, "b": -math.inf, "c": math.nan})
    assert json.loads(text) == {"a": "inf", "b": "-inf", "c": "nan"}  # no NaN literals


def test_nested_parameters_rebuild_equal():
    p = ChainParams(
        failsafe=FailsafeParams(max_xte_abort_m=1.0, geofence_local=((0, 0), (5, 0), (5, 5))),
        speed_scale=0.5,
    )
    assert build(ChainParams, loads(dumps(p))) == p
    f = FusionParams(antenna_m=(-0.5, 0.3))
    assert build(FusionParams, loads(dumps(f))) == f


@dataclass(frozen=True)
class _Old:
    a: float


@dataclass(frozen=True)
class _New:
    a: float
    learnt_lever_arm_m: tuple[float, float] = (0.0, 0.0)
    extra: list[int] = field(default_factory=list)


def test_fields_added_or_dropped_later_do_not_break_decoding():
    assert build(_New, plain(_Old(1.5))) == _New(1.5)  # an old file, a grown class
    assert build(_Old, plain(_New(2.5, (1.0, 2.0), [3]))) == _Old(2.5)  # and the reverse
