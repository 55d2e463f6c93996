"""The RobuROC4 model against worksheet 4: table 4.1, the 4.3 example, the 4.4 dynamics."""

from __future__ import annotations

import ast
import dataclasses
import math
from pathlib import Path

import pytest

from altar.vehicle import ROBUROC4, VehicleParams, VehicleState, body_speeds, step, wheel_speeds
from altar.vehicle.dynamics import wheel_targets

K = ROBUROC4.wheel_factor

# Table 4.1: commands in the base's units, outcome of the wheel pairs.
TABLE_4_1 = [
    (0.25, -0.74, "vR=0"),
    (0.25, 0.74, "vL=0"),
    (0.50, -1.47, "vR=0"),
    (0.50, 1.47, "vL=0"),
    (1.00, -2.94, "vR=0"),
    (1.00, 2.94, "vL=0"),
    (1.50, -4.41, "vR=0"),
    (1.50, 4.41, "vL=0"),
    (2.00, -5.88, "vR>0"),
    (2.00, 5.88, "vL>0"),
]


@pytest.mark.parametrize(("v_base", "w_base", "outcome"), TABLE_4_1)
def test_table_4_1_outcomes(v_base, w_base, outcome):
    # The same command in true units (both speeds × k, 4.3) gives the same wheel outcome.
    vl, vr = wheel_targets(v_base * K, w_base * K, ROBUROC4)
    wheel = vr if outcome.startswith("vR") else vl
    if outcome.endswith("=0"):
        assert abs(wheel) < 0.02 * K
    else:
        # Saturated rows: ω is clipped to the base's 5 rad/s, leaving 0.3 m/s (base units).
        assert wheel / K == pytest.approx(2.0 - 5.0 * 0.34, abs=1e-9)
        assert wheel / K == pytest.approx(0.3, abs=1e-9)


def test_worked_example_of_4_3():
    # v = 1.3 m/s, ω = 4.55 rad/s: v_R = 2.847 is clipped to the wheel maximum, v_L kept.
    vl, vr = wheel_speeds(1.3, 4.55, ROBUROC4.half_track_m)
    assert vr == pytest.approx(2.847)
    assert vl == pytest.approx(-0.247)
    tl, tr = wheel_targets(1.3, 4.55, ROBUROC4)
    assert tr == pytest.approx(2.59) and tl == pytest.approx(-0.247)
    v, w = body_speeds(tl, tr, ROBUROC4.half_track_m)
    assert v == pytest.approx(1.2, abs=0.05)
    assert w == pytest.approx(4.2, abs=0.05)
    # With the 2.6 m/s the worksheet rounds to, the figures are 1.18 and 4.19.
    assert body_speeds(-0.247, 2.6, 0.34) == pytest.approx((1.1765, 4.1868), abs=1e-3)


def test_kinematics_round_trip():
    for v, w in [(0.0, 0.0), (1.0, 0.5), (-0.7, 2.0), (2.0, -3.0)]:
        assert body_speeds(*wheel_speeds(v, w, 0.34), 0.34) == pytest.approx((v, w))


def _run(cmd, seconds, state=None, dt=0.01, slip=0.0):
    s = state or VehicleState()
    for _ in range(round(seconds / dt)):
        s = step(s, cmd, dt, ROBUROC4, slip)
    return s


def test_constant_acceleration_and_deceleration_per_wheel_pair():
    s = _run((2.59, 0.0), 0.5)
    assert s.v_left_mps == pytest.approx(2.12 * 0.5)
    s = _run((2.59, 0.0), 2.0)
    assert s.v_left_mps == pytest.approx(2.59)
    t_stop = 2.59 / 2.73
    s2 = _run((0.0, 0.0), 0.5, s)
    assert s2.v_left_mps == pytest.approx(2.59 - 2.73 * 0.5)
    s3 = _run((0.0, 0.0), t_stop + 0.05, s)
    assert s3.v_left_mps == 0.0 and s3.v_right_mps == 0.0


def test_wheel_speeds_never_exceed_the_maximum():
    s = _run((2.6, 3.0), 3.0)
    assert max(abs(s.v_left_mps), abs(s.v_right_mps)) <= 2.59 + 1e-12


def test_straight_run_distance_and_turn_rate():
    s = _run((1.0, 0.0), 10.0)
    # 1 m/s reached after 1/2.12 s: distance = 10 − 0.5/2.12.
    assert s.x_m == pytest.approx(10.0 - 0.5 / 2.12, abs=0.01)
    assert abs(s.y_m) < 1e-9
    s = _run((0.0, 1.0), 2 * math.pi + 0.5)
    # Wheels ±0.34 m/s reached after 0.16 s; heading wraps to (−π, π].
    assert -math.pi < s.heading_rad <= math.pi


def test_yaw_slip_reduces_the_true_turn_rate():
    s = VehicleState(v_left_mps=0.66, v_right_mps=1.34)
    assert s.speeds(0.34, 0.0) == pytest.approx((1.0, 1.0))
    assert s.speeds(0.34, 0.25) == pytest.approx((1.0, 0.75))
    a = _run((1.0, 1.0), 3.0, s)
    b = _run((1.0, 1.0), 3.0, s, slip=0.25)
    assert a.heading_rad == pytest.approx(3.0, abs=0.01)
    assert b.heading_rad == pytest.approx(2.25, abs=0.01)


def test_parameters_validate_and_convert_units():
    assert ROBUROC4.max_linear_input_mps == pytest.approx(2.6)
    assert ROBUROC4.max_angular_input_radps == pytest.approx(6.5)
    assert ROBUROC4.track_width_m == 0.685 and ROBUROC4.length_m == 1.38
    with pytest.raises(ValueError, match="wheel_factor"):
        VehicleParams(wheel_factor=0.0)


# --- one vehicle description: no copies of its figures in the laws, limiters and planner ------

SRC = Path(__file__).resolve().parents[2] / "src" / "altar"
#: Modules that must take the vehicle's figures from VehicleParams.
VEHICLE_USERS = sorted(
    [
        *(SRC / "guidance").glob("*.py"),
        *(SRC / "control").glob("*.py"),
        SRC / "planning" / "corner.py",
        SRC / "planning" / "segments.py",
        SRC / "planning" / "join.py",
    ]
)


def _vehicle_figures() -> set[float]:
    """The RobuROC4's distinctive numbers and the ones derived from them by hand. The base's
    round limits (2 m/s, 5 rad/s) and the 1.3 wheel factor are left out: as literals they are
    also gains and tunings."""
    v = ROBUROC4
    skip = {"base_max_linear_mps", "base_max_angular_radps", "wheel_factor"}
    figures = {round(getattr(v, f.name), 6) for f in dataclasses.fields(v) if f.name not in skip}
    c = v.half_track_m
    figures |= {round(x, 6) for x in (2 * c, 3 * c, v.length_m / 2, v.max_linear_input_mps)}
    return figures


def _numbers(path: Path) -> list[tuple[int, float]]:
    """Numeric literals in the code (comments and docstrings aside) with their lines."""
    return [
        (node.lineno, round(float(node.value), 6))
        for node in ast.walk(ast.parse(path.read_text(), str(path)))
        if isinstance(node, ast.Constant)
        and isinstance(node.value, int | float)
        and not isinstance(node.value, bool)
    ]


@pytest.mark.parametrize(
    "path",
    [p for p in VEHICLE_USERS if p.exists()],
    ids=lambda p: f"{p.parent.name}/{p.name}",
)
def test_no_copied_vehicle_figures(path: Path) -> None:
    figures = _vehicle_figures()
    copies = [(line, x) for line, x in _numbers(path) if x in figures]
    assert not copies, f"{path.name} copies vehicle figures (line, value): {copies}"


def test_the_scan_finds_a_copy(tmp_path: Path) -> None:
    bad = tmp_path / "bad.py"
    bad.write_text("# 0.34 in a comment is fine\nHALF_TRACK = 0.34\nX = 3 * 1.0\n")
    assert [x for _, x in _numbers(bad) if x in _vehicle_figures()] == [0.34]
