"""`altar study`: many randomized missions from a distribution file, summarised per controller."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from altar.guidance.registry import available_controllers, make_controller
from altar.study import STUDY_SEED as DEFAULT_SEED

DEFAULT_RUNS = 100


def register(sub: Any) -> None:
    p = sub.add_parser(
        "study",
        help="run many randomized missions drawn from a distribution file; figures per controller",
        description=(
            "Draw N scenarios from a distribution file (docs/study.md), simulate each with every "
            "controller given, and report per controller the counts of failures (not reached, "
            "limit cycles, segments not acquired, reversals, failsafe stops), p50/p90/p99/max of "
            "every metric and the failing draws. Draw i depends only on (seed, i): the figures "
            "are the same whatever --jobs or backend. Exit 0 when the study ran (whatever it "
            "found), 1 if a run crashed, 2 for a bad option or distribution."
        ),
    )
    p.add_argument(
        "--distribution",
        metavar="FILE",
        help="distribution TOML (default: the packaged public scenarios/study-field.toml)",
    )
    p.add_argument(
        "--runs",
        type=int,
        default=DEFAULT_RUNS,
        metavar="N",
        help=f"number of draws (default {DEFAULT_RUNS})",
    )
    p.add_argument(
        "--seed",
        type=int,
        default=DEFAULT_SEED,
        metavar="S",
        help=f"study seed, an integer ≥ 0 (default {DEFAULT_SEED}, the documented one)",
    )
    p.add_argument(
        "--controller",
        metavar="NAME",
        action="append",
        help="guidance law, repeatable (default: default; known: "
        f"{', '.join(available_controllers())})",
    )
    backend = p.add_mutually_exclusive_group()
    backend.add_argument(
        "--jobs",
        type=int,
        metavar="J",
        help="local worker processes (default: one per available core)",
    )
    backend.add_argument(
        "--dask",
        metavar="ADDRESS",
        help="run on an existing Dask distributed scheduler, e.g. tcp://HOST:8786 "
        "(needs pip install 'altar[cluster]')",
    )
    p.add_argument(
        "--out",
        metavar="DIR",
        help="write scenarios/NNNN.toml (every draw), runs.csv, summary.json and cdf.png into "
        "this new (or empty) directory",
    )
    p.add_argument(
        "--json", action="store_true", help="print the summary as JSON (as summary.json holds)"
    )
    p.set_defaults(func=run)


def _fail(message: str) -> int:
    print(f"altar study: {message}", file=sys.stderr)
    return 2


def _check_out(out: str) -> str | None:
    p = Path(out)
    if p.exists() and not p.is_dir():
        return f"--out {out}: exists and is not a directory"
    if p.is_dir() and any(p.iterdir()):
        return f"--out {out}: directory is not empty (give a new one, so no old draw is mixed in)"
    return None


def run(args: argparse.Namespace) -> int:
    from altar.study.distribution import DistributionError
    from altar.study.runner import (
        BackendError,
        DaskBackend,
        LocalBackend,
        StudyError,
        default_jobs,
        load_distribution,
        plan,
        progress_bar,
        run_tasks,
        tasks_for,
    )
    from altar.study.summary import summarize, summary_json

    if args.runs < 1:
        return _fail(f"--runs {args.runs}: must be ≥ 1")
    if args.seed < 0:
        return _fail(f"--seed {args.seed}: must be ≥ 0")
    if args.jobs is not None and args.jobs < 1:
        return _fail(f"--jobs {args.jobs}: must be ≥ 1")
    if args.dask is not None and "://" not in args.dask:
        return _fail(f"--dask {args.dask}: give the scheduler address as tcp://HOST:PORT")
    controllers = list(dict.fromkeys(args.controller or ["default"]))
    for name in controllers:
        try:
            make_controller(name)
        except ValueError as e:
            return _fail(f"--controller: {e}")
    if args.out is not None and (problem := _check_out(args.out)):
        return _fail(problem)
    try:
        dist = load_distribution(args.distribution)
        draws = plan(dist, args.runs, args.seed)  # every draw checked before anything runs
    except DistributionError as e:
        return _fail(str(e))

    try:
        backend = DaskBackend(args.dask) if args.dask else LocalBackend(args.jobs or default_jobs())
    except BackendError as e:
        return _fail(str(e))
    tasks = tasks_for(draws, controllers)
    tick, close = progress_bar(len(tasks), "altar study")
    try:
        rows = run_tasks(tasks, backend, tick)
    except StudyError as e:
        close()
        print(f"altar study: {e}", file=sys.stderr)
        return 1
    finally:
        backend.close()
    close()
    label = args.distribution or "study-field"
    summary = summarize(rows, args.runs, args.seed, label, controllers)
    if args.out is not None:
        from altar.study.report import write_outputs

        try:
            write_outputs(Path(args.out), draws, rows, summary, controllers)
        except OSError as e:
            return _fail(f"--out {args.out}: {e.strerror or e}")
    if args.json:
        sys.stdout.write(summary_json(summary))
    else:
        _print_table(summary)
    return 0


def _mm(v: float | None) -> str:
    return "null" if v is None else f"{v * 1000:.1f} mm"


def _m(v: float | None) -> str:
    return "null" if v is None else f"{v:.2f} m"


def _print_table(summary: dict[str, Any]) -> None:
    runs = summary["runs"]
    print(f"{summary['distribution']}: {runs} draws at seed {summary['seed']}")
    for name, c in summary["controllers"].items():
        m = c["metrics"]

        def p(key: str, q: str, fmt: Any = _mm, metrics: Any = m) -> str:
            return str(fmt(metrics[key][q])) if key in metrics else "n/a"

        print(f"  {name}:")
        print(
            f"    not reached {c['not_reached']}, limit cycles {c['limit_cycles']}, "
            f"not acquired {c['not_acquired']}, reversals {c['reversals']}, "
            f"failsafe stops {c['failsafe_stops']} (of {runs})"
        )
        print(
            f"    settled max p50 {p('settled_max_xte_m', 'p50')}, "
            f"p90 {p('settled_max_xte_m', 'p90')}, p99 {p('settled_max_xte_m', 'p99')}"
        )
        print(
            f"    acquire p90 {p('acquire_m', 'p90', _m)}, max xte p90 {p('max_xte_m', 'p90')}, "
            f"stop error p90 {p('stop_error_m', 'p90')}"
        )
        failing = c["failing"]
        if failing:
            shown = ", ".join(str(f["run"]) for f in failing[:10])
            more = f" (+{len(failing) - 10} more)" if len(failing) > 10 else ""
            print(f"    failing draws: {shown}{more}")
