"""The default law on the field scenarios: issue 7's figures, the comparison, no reversals."""

from __future__ import annotations

from functools import cache
from pathlib import Path
from typing import Any

import pytest
from hypothesis import Phase, example, given, settings
from hypothesis import strategies as st

from altar.guidance.registry import make_controller, resolve
from altar.sim.compare import clean
from altar.sim.metrics import score
from altar.sim.run import simulate
from altar.sim.scenario import load_scenario, parse_scenario, scenario_files

ROOT = Path(__file__).resolve().parents[2]
PUBLIC = scenario_files(ROOT / "scenarios")
FIELD_PUBLIC = [
    ROOT / "scenarios" / "seed-route-field.toml",
    ROOT / "scenarios" / "rows-headland.toml",
]
FIELD_EXTRA = sorted((Path(__file__).parent / "data").glob("*.toml"))
BASELINES = ("pure_pursuit", "stanley", "rpp")


@cache
def _metrics(path: Path, controller: str, estimator: str | None = None) -> dict[str, Any]:
    sc = load_scenario(path)
    r = simulate(sc, controller, estimator=estimator, record_aims=False)
    assert r.stop_reason is None, f"{path.name}/{controller}: failsafe {r.stop_reason!r}"
    return score(r.trajectory, sc.waypoints, sc.duration_limit_s).metrics


@cache
def _clean_helmsman_time(path: Path, speed_scale: float | None = None) -> float:
    sc = clean(load_scenario(path))
    r = simulate(sc, "helmsman", speed_scale, record_aims=False)
    t = score(r.trajectory, sc.waypoints, sc.duration_limit_s).metrics["route_time_s"]
    assert t is not None
    return float(t)


def test_default_is_the_precision_law() -> None:
    assert resolve("default") == "precision"
    for name in ("helmsman", "default", *BASELINES):
        assert make_controller(name).name
    with pytest.raises(ValueError, match='estimator = "passthrough"'):
        make_controller("default-raw")


@pytest.mark.parametrize("path", FIELD_PUBLIC + FIELD_EXTRA, ids=lambda p: p.stem)
def test_must_figures_on_field_scenarios(path: Path) -> None:
    m = _metrics(path, "default")
    assert m["reached"]
    assert m["wheel_reversals"] == 0 and m["reverse_s"] == 0.0
    assert m["max_xte_m"] <= 0.150
    assert m["rms_xte_m"] <= 0.040
    assert m["max_overshoot_m"] <= 0.150
    assert m["stop_error_m"] <= 0.020
    assert m["route_time_s"] <= 1.15 * _clean_helmsman_time(path)


@pytest.mark.parametrize("path", FIELD_PUBLIC, ids=lambda p: p.stem)
def test_goal_figures_on_public_field_scenarios(path: Path) -> None:
    # The goal column as measured (docs/precision.md); a regression here is worth a look.
    m = _metrics(path, "default")
    assert m["max_xte_m"] <= 0.056
    assert m["rms_xte_m"] <= 0.015
    assert m["max_overshoot_m"] <= 0.055
    assert m["stop_error_m"] <= 0.010
    assert m["route_time_s"] <= 1.10 * _clean_helmsman_time(path)


@pytest.mark.parametrize("path", PUBLIC, ids=lambda p: p.stem)
def test_default_beats_every_baseline_and_the_helmsman(path: Path) -> None:
    ours = _metrics(path, "default")["max_xte_m"]
    for other in ("helmsman", *BASELINES):
        assert ours < _metrics(path, other)["max_xte_m"], other


@pytest.mark.parametrize("name", ["seed-route-full", "seed-route-half"])
def test_no_worse_than_the_helmsman_on_ideal_sensors(name: str) -> None:
    path = ROOT / "scenarios" / f"{name}.toml"
    ours, theirs = _metrics(path, "default"), _metrics(path, "helmsman")
    for key in ("max_xte_m", "rms_xte_m", "max_overshoot_m", "stop_error_m"):
        assert ours[key] <= theirs[key], key
    assert ours["wheel_reversals"] <= theirs["wheel_reversals"]
    assert ours["reached"]


def test_estimator_buys_precision() -> None:
    raw = _metrics(ROOT / "scenarios" / "seed-route-field.toml", "default", "passthrough")
    fused = _metrics(ROOT / "scenarios" / "seed-route-field.toml", "default")
    assert fused["max_xte_m"] * 5 < raw["max_xte_m"]


def _route(points: list[tuple[float, float]], slip: float, seed: int) -> dict[str, Any]:
    return {
        "name": "property",
        "waypoints": [list(p) for p in points],
        "duration_limit_s": 200,
        "seed": seed,
        "sensors": {
            "gps_noise_m": 0.01,
            "gps_antenna_m": [-0.5, 0.3],
            "gps_latency_s": 0.05,
            "mag_noise_deg": 0.5,
            "mag_bias_deg": 2.0,
            "degauss": {"period_s": 3.0, "duration_s": 0.2, "amplitude_deg": 12.0},
        },
        "vehicle": {"yaw_slip": slip},
    }


@given(
    legs=st.lists(
        st.tuples(st.floats(4.0, 15.0), st.floats(-170.0, 170.0)), min_size=1, max_size=3
    ),
    slip=st.floats(0.0, 0.3),
    seed=st.integers(0, 1000),
)
@example(  # found by CI: a 170° hairpin onto a 4.8 m last leg once "finished" at the turn
    legs=[(8.027541641551235, -111.38144618055301), (10.548597281002, 0.4), (4.8199, -170.0)],
    slip=0.09899893944865783,
    seed=267,
)
@settings(max_examples=6, deadline=None, phases=[Phase.explicit, Phase.reuse, Phase.generate])
def test_no_reversals_on_random_routes(
    legs: list[tuple[float, float]], slip: float, seed: int
) -> None:
    import math

    pts = [(0.0, 0.0), (8.0, 0.0)]
    heading = 0.0
    for length, turn in legs:
        heading += math.radians(turn)
        x, y = pts[-1]
        pts.append((x + length * math.cos(heading), y + length * math.sin(heading)))
    sc = parse_scenario(_route(pts, slip, seed))
    r = simulate(sc, "default", record_aims=False)
    m = score(r.trajectory, sc.waypoints, sc.duration_limit_s).metrics
    assert r.stop_reason is None
    assert m["wheel_reversals"] == 0
    assert m["reverse_s"] == 0.0
    assert m["reached"]


@settings(max_examples=200, deadline=None)
@given(
    v_now=st.floats(0.3, 2.0),
    v_target=st.floats(0.0, 2.59),
    xte=st.floats(-1.0, 1.0),
    heading_error=st.floats(-1.0, 1.0),
    dt=st.floats(0.0, 0.2),
)
# The linear limiter sheds speed for the yaw rate: the full command is judged after it.
@example(v_now=2.0, v_target=2.5, xte=0.0, heading_error=1.0, dt=0.0)
def test_off_the_path_the_speed_rises_gently(
    v_now: float, v_target: float, xte: float, heading_error: float, dt: float
) -> None:
    """Settled, the speed target is untouched; off the path it rises at most at the unsettled
    acceleration, and then one control period of the command still moves the yaw rate — at the
    base's full acceleration both wheel pairs speed up alike and the yaw rate cannot change."""
    from altar.control.limits import LimiterParams, limit_command
    from altar.guidance.default import PrecisionParams, _unsettled_speed
    from altar.vehicle.dynamics import VehicleState
    from altar.vehicle.dynamics import step as vehicle_step
    from altar.vehicle.params import ROBUROC4

    p = PrecisionParams.for_vehicle(ROBUROC4)
    v = _unsettled_speed(v_target, v_now, dt, xte, heading_error, p)
    assert v <= v_target
    settled = abs(xte) <= p.settle_xte_m and abs(heading_error) <= p.settle_heading_rad
    if settled:
        assert v == v_target
        return
    period = p.min_step_s
    assert v <= v_now + p.unsettled_accel_mps2 * max(dt, period) + 1e-12
    if v_target < v_now + 0.2:
        return
    # Speeding up with a yaw rate asked for: through the limiters, one control period of the
    # law's own command still opens the wheel pairs' difference (v_now ≥ 0.3 m/s: below the
    # limiter's 0.2 m/s no yaw rate is allowed at all, r.3).
    omega = 1.0
    limiter = LimiterParams.for_vehicle(ROBUROC4)
    before = VehicleState(v_left_mps=v_now, v_right_mps=v_now)
    v_period = _unsettled_speed(v_target, v_now, period, xte, heading_error, p)
    gentle = vehicle_step(before, limit_command(v_period, omega, limiter), period, ROBUROC4)
    v_full, w_full = limit_command(v_target, omega, limiter)
    full = vehicle_step(before, (v_full, w_full), period, ROBUROC4)
    if v_full - w_full * ROBUROC4.half_track_m >= v_now + ROBUROC4.wheel_accel_mps2 * period:
        assert full.v_right_mps - full.v_left_mps < 1e-9  # both pairs at full acceleration
    assert gentle.v_right_mps - gentle.v_left_mps >= 0.9 * p.unsettled_accel_mps2 * period
