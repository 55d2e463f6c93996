"""`altar sim`: run a scenario in-process and report the metrics of simulation.md."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from altar.cli.argtypes import output_file
from altar.guidance.registry import available_controllers, make_controller
from altar.sim.faults import FaultError
from altar.sim.metrics import score_scenario
from altar.sim.scenario import Scenario, ScenarioError, builtin_scenario, load_scenario
from altar.sim.trajectory import Trajectory

DEFAULT_SCENARIO = "seed-route-full"


def register(sub: Any) -> None:
    p = sub.add_parser(
        "sim",
        help="simulate a scenario (world + onboard chain in-process) and print its metrics",
        description=(
            "Run the world model and the onboard chain in one process. Metrics are computed from "
            "the TRUE trajectory (simulation.md). Exit 0 when the run happened, whether or not the "
            "route was reached; 2 for a bad scenario or option."
        ),
    )
    p.add_argument(
        "--scenario",
        metavar="FILE",
        help=f"scenario TOML (default: the embedded {DEFAULT_SCENARIO})",
    )
    p.add_argument(
        "--controller",
        metavar="NAME",
        help="guidance law, overriding the scenario's (known: "
        f"{', '.join(available_controllers())})",
    )
    p.add_argument(
        "--speed-scale",
        type=float,
        metavar="X",
        help="auto-mode cap, fraction (0, 1] of the maximum speeds (overrides the scenario)",
    )
    p.add_argument(
        "--estimator",
        choices=("fusion", "passthrough"),
        help="pose estimator, overriding the scenario's [robot] estimator (default: that, else "
        "the controller's own — helmsman: passthrough, the others: fusion)",
    )
    p.add_argument(
        "--log", type=output_file, metavar="FILE.csv", help="write the true trajectory as CSV"
    )
    p.add_argument(
        "--record",
        type=output_file,
        metavar="FILE.mcap",
        help="record the run (chain inputs and outputs, true pose) for `altar log` / `replay`",
    )
    p.add_argument("--json", action="store_true", help="print the metrics as one JSON object")
    p.add_argument(
        "--plot",
        metavar="DIR",
        help="write path.png, xte.png and finish.png into this directory (created if missing)",
    )
    p.add_argument(
        "--score-log",
        metavar="FILE.csv",
        help="do not simulate: score an existing trajectory log against the scenario's route",
    )
    p.set_defaults(func=run)


def _fail(message: str) -> int:
    print(f"altar sim: {message}", file=sys.stderr)
    return 2


def plot_dir_problem(option: str, value: str) -> str | None:
    """Why DIR cannot take the figures (one line), or None: checked before any work is done."""
    p = Path(value)
    if p.exists() and not p.is_dir():
        return f"{option} {value}: exists and is not a directory (give a directory for the figures)"
    for parent in p.parents:
        if parent.exists():
            if not parent.is_dir():
                return f"{option} {value}: {parent} is not a directory"
            break
    return None


def run(args: argparse.Namespace) -> int:
    if args.plot and (problem := plot_dir_problem("--plot", args.plot)):
        return _fail(problem)
    try:
        scenario = (
            load_scenario(args.scenario) if args.scenario else builtin_scenario(DEFAULT_SCENARIO)
        )
    except ScenarioError as e:
        return _fail(str(e))
    try:
        scenario.faults.measurement_level()  # before anything is written
    except FaultError as e:
        return _fail(f"{scenario.source}: {e}")
    if args.speed_scale is not None and not 0.0 < args.speed_scale <= 1.0:
        return _fail(f"--speed-scale {args.speed_scale} is not in (0, 1]")
    controller = args.controller or scenario.controller
    try:
        make_controller(controller)
    except ValueError as e:
        key = "--controller" if args.controller else f"{scenario.source}: controller"
        return _fail(f"{key}: {e}")

    if args.score_log:
        try:
            trajectory = Trajectory.read_csv(args.score_log)
        except (OSError, ValueError) as e:
            return _fail(str(e))
        # The log's mode column tells whether a failsafe stopped the run (metrics.log_safety_stop).
        scored = score_scenario(trajectory, scenario)
        _add_field(scenario, trajectory, scored, args.plot)
        _report(args, scenario, controller, scored.metrics)
        return 0

    from altar.sim.run import simulate  # imported late: `altar --help` stays fast

    recorder = None
    if args.record:
        if not args.record.endswith(".mcap"):
            return _fail(f"--record {args.record}: the file name must end in .mcap")
        from altar.recorder.sim import SimRecorder

        recorder = SimRecorder.to_file(Path(args.record), scenario)
        if recorder.failed is not None:
            return _fail(f"--record {recorder.failed}")
    result = simulate(
        scenario, controller, args.speed_scale, estimator=args.estimator, recorder=recorder
    )
    if recorder is not None:
        recorder.close()
        if recorder.failed is not None:
            return _fail(f"--record {recorder.failed}")
    scoring = score_scenario(
        result.trajectory, scenario, safety_stop=result.stop_reason is not None
    )
    _add_field(scenario, result.trajectory, scoring, args.plot)
    if args.log:
        try:
            result.trajectory.write_csv(args.log)
        except OSError as e:
            return _fail(f"--log {args.log}: {e.strerror or e}")
    if args.plot:
        from altar.sim.plots import write_plots

        try:
            write_plots(result, scoring, args.plot)
        except OSError as e:
            return _fail(f"--plot {args.plot}: {e.strerror or e}")
    _report(args, scenario, controller, scoring.metrics, result.stop_reason)
    return 0


def _add_field(scenario: Scenario, tr: Trajectory, scoring: Any, plot: str | None) -> None:
    """With [field]: segment kinds, the log's working column, the coverage figures and the log's
    local frame as "origin" (docs/field.md)."""
    if scenario.field_run is None:
        return
    scoring.metrics.setdefault("origin", {"lat": scenario.origin[0], "lon": scenario.origin[1]})
    from altar.fieldwork.simfield import field_report

    figures, cov = field_report(scenario.field_run, tr, scoring)
    scoring.metrics["field"] = figures
    if plot:
        from altar.fieldwork.plots import write_coverage_plot

        write_coverage_plot(scenario.field_run.plan, cov, plot, (tr.x, tr.y))


def _mm(value: float | None) -> str:
    return "n/a" if value is None else f"{value * 1000:.0f} mm"


def _report(
    args: argparse.Namespace,
    scenario: Scenario,
    controller: str,
    m: dict[str, Any],
    stop_reason: object = None,
) -> None:
    cut = (
        f"the duration limit ({scenario.duration_limit_s:g} s, duration_limit_s) ended the run "
        "before the route was finished"
    )
    if args.json:
        print(json.dumps(m))
        if m["duration_limited"]:
            print(f"altar sim: {cut}", file=sys.stderr)
        return
    scale = args.speed_scale if args.speed_scale is not None else scenario.speed_scale
    print(f"{scenario.name}: controller {controller}, speed scale {scale:g}")
    if stop_reason is not None:
        print(f"  safety stop: {stop_reason!r}")
    elif m["safety_stop"]:
        print("  safety stop (the log leaves auto mid-route)")
    if m["reached"]:
        print(f"  route reached in {m['route_time_s']:.2f} s")
    else:
        print("  route NOT reached")
    if m["duration_limited"]:
        print(f"  {cut}")

    def ok(good: bool) -> str:
        return "ok" if good else "FAIL"

    xte = m["max_xte_m"]
    print(
        f"  r.1 max cross-track {_mm(xte)} (±55 mm: {ok(xte is not None and xte <= 0.055)}),"
        f" RMS {_mm(m['rms_xte_m'])}, overshoot {_mm(m['max_overshoot_m'])}"
    )
    acq = m["acquire_m"]
    print(
        f"  join {'n/a (a segment never acquired)' if acq is None else f'{acq:.2f} m'} along"
        f" track at worst; settled (from 2 m past acquisition) max {_mm(m['settled_max_xte_m'])},"
        f" RMS {_mm(m['settled_rms_xte_m'])}"
    )
    stop = m["stop_error_m"]
    print(f"  r.2 stop error {_mm(stop)} (≤ 55 mm: {ok(stop is not None and stop <= 0.055)})")
    print(
        f"  r.3 wheel reversals {m['wheel_reversals']} ({ok(m['wheel_reversals'] == 0)}),"
        f" reversing {m['reverse_s']:.2f} s"
    )
    f = m.get("field")
    if f is not None:
        print(
            f"  field: coverage {100 * f['coverage_ratio']:.2f} %,"
            f" skipped {f['skipped_m2']:.2f} m², overlap {f['overlap_pp']:+.2f} pp,"
            f" body outside {f['outside_m2']:.3f} m²,"
            f" crop trodden {f['crop_trodden_m2']:.2f} m²"
        )
    for s in m["segments"]:
        if s.get("skipped"):
            print(f"    segment {s['segment']}: passed over (no sample in it: too short)")
            continue
        state = f"acquired after {s['acquire_m']:.2f} m" if s["acquired"] else "NOT acquired"
        print(
            f"    segment {s['segment']}: {state}, max {_mm(s['max_xte_m'])},"
            f" RMS {_mm(s['rms_xte_m'])}, overshoot {_mm(s['max_overshoot_m'])},"
            f" settled max {_mm(s['settled_max_xte_m'])}"
        )


__all__ = ["DEFAULT_SCENARIO", "plot_dir_problem", "register", "run"]
