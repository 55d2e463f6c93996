"""`altar sim` end to end: the worksheets' 5.5 figures, logs that recompute, plots, summaries."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from altar.cli import main
from altar.estimation.estimator import Estimator
from altar.estimation.passthrough import PassthroughEstimator
from altar.sim.metrics import score_scenario
from altar.sim.run import simulate
from altar.sim.scenario import load_scenario
from altar.sim.trajectory import COLUMNS, Trajectory
from altar.vehicle.params import VehicleParams

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"


def _metrics(name, controller="helmsman", **kw):
    sc = load_scenario(SCENARIOS / f"{name}.toml")
    r = simulate(sc, controller, **kw)
    return r, score_scenario(r.trajectory, sc, safety_stop=r.stop_reason is not None).metrics


@pytest.fixture(scope="module")
def full():
    return _metrics("seed-route-full")


@pytest.fixture(scope="module")
def half():
    return _metrics("seed-route-half")


def test_seed_route_full_overshoots_about_half_a_metre_after_the_turns(full):
    _, m = full
    assert 0.3 <= m["max_overshoot_m"] <= 0.8
    # Every turn overshoots (figure 5.12): segments 1–4 each by more than 0.3 m.
    assert all(s["max_overshoot_m"] > 0.3 for s in m["segments"][1:])
    assert m["reached"] and m["wheel_reversals"] == 0 and m["reverse_s"] == 0.0
    assert m["stop_error_m"] <= 0.055


def test_seed_route_half_overshoots_at_most_half_of_full_speed(full, half):
    _, mf = full
    _, mh = half
    assert mh["max_overshoot_m"] <= mf["max_overshoot_m"] / 2
    assert mh["reached"] and mh["wheel_reversals"] == 0 and mh["stop_error_m"] <= 0.055
    assert mh["route_time_s"] > mf["route_time_s"] * 1.5


def test_same_seed_same_run():
    a, ma = _metrics("seed-route-field")
    b, mb = _metrics("seed-route-field")
    assert ma == mb and a.trajectory.x == b.trajectory.x


def test_speed_scale_option_overrides_the_scenario(full):
    _, m = _metrics("seed-route-full", speed_scale=0.5)
    _, mh = _metrics("seed-route-half")
    assert m == mh


def test_json_log_and_recompute(tmp_path, capsys):
    log = tmp_path / "run.csv"
    args = [
        "sim",
        "--scenario",
        str(SCENARIOS / "seed-route-full.toml"),
        "--controller",
        "helmsman",
    ]
    assert main([*args, "--json", "--log", str(log)]) == 0
    metrics = json.loads(capsys.readouterr().out)
    assert set(metrics) == {
        "max_xte_m",
        "rms_xte_m",
        "max_overshoot_m",
        "stop_error_m",
        "wheel_reversals",
        "reverse_s",
        "route_time_s",
        "reached",
        "acquire_m",
        "settled_max_xte_m",
        "settled_rms_xte_m",
        "safety_stop",
        "duration_limited",
        "origin",
        "segments",
    }
    assert set(metrics["segments"][0]) == {
        "segment",
        "acquired",
        "max_xte_m",
        "rms_xte_m",
        "max_overshoot_m",
        "acquire_m",
        "settled_max_xte_m",
        "settled_rms_xte_m",
    }
    assert 0.3 <= metrics["max_overshoot_m"] <= 0.8 and metrics["wheel_reversals"] == 0
    with open(log, newline="") as f:
        rows = list(csv.reader(f))
    assert tuple(rows[0]) == COLUMNS
    assert all(float(c) == float(c) for row in rows[1:] for c in row)  # every cell numeric
    t = [float(r[0]) for r in rows[1:]]
    assert t[1] - t[0] == pytest.approx(0.01)  # one row per 100 Hz step
    # The log alone recomputes to the same metrics, in-process and through the CLI.
    sc = load_scenario(SCENARIOS / "seed-route-full.toml")
    assert score_scenario(Trajectory.read_csv(log), sc).metrics == metrics
    assert main([*args, "--json", "--score-log", str(log)]) == 0
    assert json.loads(capsys.readouterr().out) == metrics


def test_log_ends_half_a_second_after_the_standstill(full):
    r, _ = full
    tr = r.trajectory
    assert r.route_finished_s is not None
    assert all(abs(v) < 0.01 for v in tr.v[-50:])
    assert tr.t[-1] < 60


def test_plots_and_readable_summary(tmp_path, capsys):
    assert (
        main(
            ["sim", "--scenario", str(SCENARIOS / "seed-route-half.toml"), "--plot", str(tmp_path)]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert "seed-route-half" in out and "r.1 max cross-track" in out and "r.3 wheel" in out
    for name in ("path.png", "xte.png", "finish.png"):
        data = (tmp_path / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000


def test_unreachable_route_still_exits_0(tmp_path, capsys):
    p = tmp_path / "short.toml"
    p.write_text('waypoints = [[0, 0], [100, 0]]\nduration_limit_s = 5\ncontroller = "helmsman"\n')
    assert main(["sim", "--scenario", str(p), "--json"]) == 0
    m = json.loads(capsys.readouterr().out)
    assert m["reached"] is False and m["stop_error_m"] is None and m["route_time_s"] is None


def test_acceptance_test2_turns_round_without_reversing():
    _, m = _metrics("acceptance-test2")
    assert m["reached"] and m["wheel_reversals"] == 0 and m["reverse_s"] == 0.0


def test_gps_outage_longer_than_the_bridge_stops_the_run(tmp_path):
    p = tmp_path / "outage.toml"
    p.write_text(
        'waypoints = [[0, 0], [60, 0]]\ncontroller = "helmsman"\n'
        "[sensors]\ngps_outages = [[5.0, 9.0]]\n"
    )
    sc = load_scenario(p)
    r = simulate(sc)
    assert r.stop_reason is not None and r.stop_reason.value == 0x03
    m = score_scenario(r.trajectory, sc, safety_stop=True).metrics
    assert not m["reached"] and m["safety_stop"]
    assert score_scenario(r.trajectory, sc).metrics == m  # the log shows the stop too


def test_a_true_wheel_factor_unlike_the_configured_one_changes_the_motion(tmp_path):
    # The robot is configured for 1.3 ([robot]); wheels that really are 1.0 move it 1/1.3 as
    # fast. The truth changes the motion, never the chain's configuration.
    base = 'waypoints = [[0, 0], [30, 0]]\ncontroller = "helmsman"\n[robot]\nwheel_factor = 1.3\n'
    p1, p2 = tmp_path / "a.toml", tmp_path / "b.toml"
    p1.write_text(base)
    p2.write_text(base + "[vehicle]\nwheel_factor = 1.0\n")
    ma = _metrics_of(p1)
    mb = _metrics_of(p2)
    assert mb["route_time_s"] > ma["route_time_s"] * 1.15
    assert mb["reached"] and mb["stop_error_m"] < 0.055
    seen: list[float] = []

    def spy(params: VehicleParams) -> Estimator:
        seen.append(params.wheel_factor)
        return PassthroughEstimator(params.half_track_m)

    for p in (p1, p2):
        simulate(load_scenario(p), estimator_factory=spy, record_aims=False)
    assert seen == [1.3, 1.3]


def test_a_true_antenna_unlike_the_configured_one_changes_the_motion_not_the_chain(tmp_path):
    base = "waypoints = [[0, 0], [30, 0]]\n[robot]\ngps_antenna_m = [-0.5, 0.0]\n"
    p1, p2 = tmp_path / "a.toml", tmp_path / "b.toml"
    p1.write_text(base + "[sensors]\ngps_antenna_m = [-0.5, 0.0]\n")
    p2.write_text(base + "[sensors]\ngps_antenna_m = [-0.5, 0.1]\n")
    s1, s2 = load_scenario(p1), load_scenario(p2)
    assert s1.configured_antenna_m == s2.configured_antenna_m == (-0.5, 0.0)
    t1 = simulate(s1, "default", record_aims=False).trajectory
    t2 = simulate(s2, "default", record_aims=False).trajectory
    # Told the antenna is on the axis while it is 10 cm left, the robot steers the wrong point.
    assert abs(t1.y[len(t1) // 2] - t2.y[len(t2) // 2]) > 0.03


def _metrics_of(path):
    sc = load_scenario(path)
    r = simulate(sc)
    return score_scenario(r.trajectory, sc, safety_stop=r.stop_reason is not None).metrics
