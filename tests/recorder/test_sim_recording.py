"""`altar sim --record`: the file Foxglove opens, and a replay that reruns the real chain."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import pytest

from altar.cli import main
from altar.control.limits import LimiterParams
from altar.recorder import schemas as ch
from altar.recorder.logtools import export_csv, truth_rows
from altar.recorder.mcap_sink import McapSink
from altar.recorder.reader import read_log
from altar.recorder.recorder import Recorder
from altar.recorder.replay import chain_inputs, recorded_setup, replay
from altar.recorder.sim import SimRecorder
from altar.sim.run import simulate
from altar.sim.scenario import parse_scenario
from altar.sim.trajectory import Trajectory

SCENARIO = parse_scenario(
    {
        "name": "recorder-L",
        "origin": {"lat": 57.0147, "lon": 9.986},
        "waypoints": [[0, 0], [12, 0], [12, 8]],
        "sensors": {"gps_noise_m": 0.01, "mag_noise_deg": 0.5, "gps_antenna_m": [-0.4, 0.2]},
        "controller": "default",
    }
)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    path = tmp_path_factory.mktemp("rec") / "run.mcap"
    rec = SimRecorder.to_file(path, SCENARIO)
    result = simulate(SCENARIO, recorder=rec)
    rec.close()
    return path, result


def _stripped(src: Path, dst: Path, drop: frozenset[str]) -> Path:
    """A copy of the recording without some topics (the configuration is kept)."""
    log = read_log(src)
    sink = McapSink(dst)
    for name, data in log.metadata.items():
        sink.add_metadata(name, data)
    specs = {s.topic: s for s in vars(ch).values() if isinstance(s, ch.ChannelSpec)}
    for m in log.messages:
        if m.topic not in drop:
            sink.write(specs[m.topic], m.log_time_ns, m.data)
    sink.close()
    return dst


def test_recording_uses_foxglove_schemas_and_holds_the_run(recorded):
    path, result = recorded
    log = read_log(path)
    assert not log.truncated
    names = log.schema_names
    assert names["/gps/fix"] == names["/pose/fix"] == "foxglove.LocationFix"
    assert names["/tf"] == "foxglove.FrameTransform" and names["/log"] == "foxglove.Log"
    counts = log.counts
    fixes = [r for r in chain_inputs(log) if r["kind"] == "position"]
    assert counts["/gps/fix"] == len(fixes) > 100  # one LocationFix per fix received
    assert len(truth_rows(log)) == len(result.trajectory.t)
    frames = {r["child_frame_id"] for r in log.topic("/tf")}
    assert frames == {"base_link", "truth"}
    fix = next(log.topic("/gps/fix"))
    assert fix["latitude"] == pytest.approx(57.0147, abs=1e-3)
    assert log.meta("altar.chain")["controller"] == "default"
    assert log.meta("altar.chain")["estimator"] == "fusion"


def test_replay_is_identical_bit_for_bit(recorded):
    report = replay(read_log(recorded[0]))
    assert report.cycles > 200
    assert report.identical == report.cycles
    assert report.max_diff_v_mps == report.max_diff_omega_radps == 0.0
    assert not report.what_if


def test_replay_still_matches_with_commands_and_estimator_stripped(recorded, tmp_path):
    src = recorded[0]
    bare = _stripped(src, tmp_path / "bare.mcap", ch.DERIVED_TOPICS)
    bare_log = read_log(bare)
    assert not set(bare_log.counts) & ch.DERIVED_TOPICS
    with pytest.raises(Exception, match="--reference"):
        replay(bare_log)  # nothing of its own to compare with
    report = replay(bare_log, reference=read_log(src))
    assert report.identical == report.cycles > 200


def test_changing_one_tunable_makes_replay_differ(recorded):
    log = read_log(recorded[0])
    setup = recorded_setup(log)
    limiter = LimiterParams(**{**vars_of(setup.chain_params.limiter), "max_wheel_speed_mps": 2.0})
    report = replay(
        log, setup=replace(setup, chain_params=replace(setup.chain_params, limiter=limiter))
    )
    assert report.what_if
    assert report.identical < report.cycles
    assert report.max_diff_v_mps > 0.0


def vars_of(obj):
    return {f: getattr(obj, f) for f in obj.__dataclass_fields__}


def test_another_law_is_an_open_loop_what_if(recorded):
    report = replay(read_log(recorded[0]), controller="stanley")
    assert report.what_if and report.identical < report.cycles


def test_export_gives_the_true_trajectory_exactly(recorded, tmp_path):
    path, result = recorded
    out, source, rows = export_csv(read_log(path), tmp_path / "true.csv")
    assert source == "truth" and out.name == "true.csv"
    tr = Trajectory.read_csv(out)
    assert rows == len(result.trajectory.t)
    assert tr.x == result.trajectory.x and tr.heading == result.trajectory.heading


def test_cli_replay_json_info_plot_export(recorded, tmp_path, capsys):
    path = str(recorded[0])
    assert main(["replay", path, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["cycles"] == out["identical"] > 200
    assert out["max_diff_v_mps"] == 0.0 and out["max_diff_omega_radps"] == 0.0
    assert main(["log", "info", path, "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["trajectory_source"] == "truth" and info["topics"]["/gps/fix"]["count"] > 100
    assert main(["log", "plot", path, "--out", str(tmp_path / "png")]) == 0
    pngs = sorted(p.name for p in (tmp_path / "png").iterdir())
    assert pngs == ["failsafes.png", "innovations.png", "path.png", "speed.png", "xte.png"]
    csv = tmp_path / "t.csv"
    assert main(["log", "export", path, "--csv", str(csv)]) == 0
    capsys.readouterr()
    assert main(["replay", path, "--controller", "nope"]) == 2
    assert "nope" in capsys.readouterr().err


def test_cli_errors_are_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"not an mcap file at all")
    assert main(["log", "info", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("altar log:") and "\n" not in err
    assert main(["replay", str(tmp_path / "missing.mcap")]) == 2
    assert "missing.mcap" in capsys.readouterr().err


def test_hardware_style_export_says_it_is_the_estimate(tmp_path):
    path = tmp_path / "est.mcap"
    sink = McapSink(path)
    rec = Recorder([sink])
    full = SimRecorder(rec, SCENARIO)
    # A recorder without truth: what a robot on hardware writes.
    result = simulate(SCENARIO, recorder=_NoTruth(full))
    full.close()  # the recorder's close: it encodes what it still holds, then closes the file
    log = read_log(path)
    out, source, rows = export_csv(log, tmp_path / "run.csv")
    assert source == "estimate" and out.name == "run.estimate.csv"
    assert rows > 200 and len(result.trajectory.t) > rows


class _NoTruth:
    def __init__(self, inner):
        self.inner = inner

    def adopt(self, chain, controller, params):
        return self.inner.adopt(chain, controller, params)

    def on_truth(self, t_s, *row):
        pass


def test_replay_with_a_robot_configuration_is_a_what_if(recorded, tmp_path, capsys):
    cfg = tmp_path / "robot.toml"
    cfg.write_text(
        '[controller]\nname = "default"\nspeed_scale = 0.5\n'
        '[gps]\nport = "/dev/null"\n[compass]\nport = "/dev/null"\n'
        "[vehicle]\nantenna_m = [-0.4, 0.2]\n",
        encoding="utf-8",
    )
    assert main(["replay", str(recorded[0]), "--config", str(cfg)]) == 0
    out = capsys.readouterr().out
    assert "what-if (open loop)" in out and "first difference" in out
    bad = tmp_path / "bad.toml"
    bad.write_text("[controller]\nnmae = 1\n", encoding="utf-8")
    assert main(["replay", str(recorded[0]), "--config", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert "bad.toml" in err and "\n" not in err
