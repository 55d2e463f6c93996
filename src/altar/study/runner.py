"""Running a study: draws planned up front, then one task per (draw, controller) on a backend.

Local worker processes by default; an existing Dask distributed cluster when given its address.
A task carries the draw's TOML text, exactly what `scenarios/NNNN.toml` holds, so every figure
comes from the file a user replays with `altar sim --scenario`.
"""

from __future__ import annotations

import importlib
import os
import sys
import tomllib
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from altar.sim.scenario import Scenario, ScenarioError, parse_scenario
from altar.study.distribution import Distribution, DistributionError, parse_distribution
from altar.study.sampler import draw
from altar.study.summary import RunRow
from altar.study.tomlfile import dumps

#: The public distribution (scenarios/study-field.toml), packaged so `altar study` needs no tree.
BUILTIN_DISTRIBUTION = "study-field"


class StudyError(Exception):
    """A run that crashed: one line naming the run, controller and draw."""


class BackendError(StudyError):
    """The backend cannot be used (a usage error: it names the bad value)."""


@dataclass(frozen=True, slots=True)
class Draw:
    run: int
    text: str  # the scenario file
    scenario: Scenario


@dataclass(frozen=True, slots=True)
class Task:
    run: int
    controller: str
    text: str
    source: str


def load_distribution(path: str | Path | None) -> Distribution:
    """A distribution file, or the packaged public one when `path` is None."""
    if path is None:
        ref = resources.files("altar.study").joinpath(
            "distributions", f"{BUILTIN_DISTRIBUTION}.toml"
        )
        text, name, source = ref.read_text(encoding="utf-8"), BUILTIN_DISTRIBUTION, "<builtin>"
    else:
        p = Path(path)
        try:
            text = p.read_text(encoding="utf-8")
        except OSError as e:
            raise DistributionError(
                str(p), "-", f"cannot read the file: {e.strerror or e}"
            ) from None
        name, source = p.stem, str(p)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise DistributionError(source, "-", f"not valid TOML: {e}") from None
    return parse_distribution(data, name, source)


def plan(dist: Distribution, runs: int, seed: int) -> list[Draw]:
    """Every draw, written and re-read as the scenario contract does (raises on a bad draw)."""
    out = []
    for i in range(runs):
        text = dumps(draw(dist, seed, i))
        source = f"{dist.source} draw {i}"
        try:
            scenario = parse_scenario(tomllib.loads(text), source)
        except ScenarioError as e:
            raise DistributionError(source, e.key, e.problem) from None
        out.append(Draw(i, text, scenario))
    return out


def evaluate(scenario: Scenario, controller: str) -> dict[str, Any]:
    """The metrics `altar sim --scenario FILE --controller NAME --json` prints for this run."""
    from altar.sim.metrics import score_scenario
    from altar.sim.run import simulate

    result = simulate(scenario, controller, record_aims=False)
    return score_scenario(
        result.trajectory, scenario, safety_stop=result.stop_reason is not None
    ).metrics


def run_task(task: Task) -> dict[str, Any]:
    """One run in a worker (module-level so processes and Dask can pickle it by reference)."""
    return evaluate(parse_scenario(tomllib.loads(task.text), task.source), task.controller)


Progress = Callable[[], None]


class LocalBackend:
    """Worker processes on this machine (in-process for one job: no pool to start)."""

    def __init__(self, jobs: int) -> None:
        self.jobs = jobs

    def map(self, tasks: Sequence[Task], tick: Progress) -> list[dict[str, Any]]:
        if self.jobs <= 1:
            results = []
            for t in tasks:
                try:
                    results.append(run_task(t))
                except Exception as e:  # a bug in one run: name it, stop the study
                    raise StudyError(_task_failed(t, e)) from e
                tick()
            return results
        return _run_processes(tasks, self.jobs, tick)

    def close(self) -> None:
        pass


class DaskBackend:
    """An existing Dask distributed scheduler; connected at once, so a bad address fails before
    anything runs."""

    def __init__(self, address: str, timeout_s: float = 10.0) -> None:
        try:
            # Only partly typed (Client, as_completed are not): used through Any.
            self.distributed: Any = importlib.import_module("distributed")
        except ImportError:
            raise BackendError(
                "--dask needs Dask distributed: pip install 'altar[cluster]'"
            ) from None
        try:
            self.client = self.distributed.Client(
                address, timeout=f"{timeout_s}s", set_as_default=False
            )
        except (OSError, TimeoutError, ValueError) as e:
            raise BackendError(f"--dask {address}: cannot connect: {e}") from None

    def map(self, tasks: Sequence[Task], tick: Progress) -> list[dict[str, Any]]:
        futures = self.client.map(run_task, list(tasks), pure=False)
        index = {f.key: i for i, f in enumerate(futures)}
        results: list[dict[str, Any] | None] = [None] * len(tasks)
        try:
            for f in self.distributed.as_completed(futures, loop=self.client.loop):
                i = index[f.key]
                if f.status == "error":
                    raise StudyError(_task_failed(tasks[i], f.exception()))
                results[i] = f.result()
                tick()
        except BaseException:
            self.client.cancel(futures)
            raise
        return [r for r in results if r is not None]

    def close(self) -> None:
        self.client.close()


def run_tasks(
    tasks: Sequence[Task],
    backend: LocalBackend | DaskBackend,
    progress: Progress | None = None,
) -> list[RunRow]:
    """Run every task; rows in task order, whatever order the backend finished them in."""
    results = backend.map(tasks, progress or (lambda: None))
    return [RunRow(t.run, t.controller, m) for t, m in zip(tasks, results, strict=True)]


def _task_failed(task: Task, e: BaseException | None) -> str:
    return f"run {task.run} ({task.controller}, {task.source}) failed: {type(e).__name__}: {e}"


def _run_processes(tasks: Sequence[Task], jobs: int, tick: Progress) -> list[dict[str, Any]]:
    results: list[dict[str, Any] | None] = [None] * len(tasks)
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        index: dict[Future[dict[str, Any]], int] = {
            pool.submit(run_task, t): i for i, t in enumerate(tasks)
        }
        try:
            # As each run completes (not all at the end), so the progress bar moves.
            for f in as_completed(index):
                i = index[f]
                e = f.exception()
                if e is not None:
                    raise StudyError(_task_failed(tasks[i], e))
                results[i] = f.result()
                tick()
        except BaseException:
            pool.shutdown(wait=False, cancel_futures=True)
            raise
    return [r for r in results if r is not None]


def default_jobs() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def progress_bar(total: int, desc: str) -> tuple[Progress, Callable[[], None]]:
    """A tqdm bar on stderr: (tick, close)."""
    from tqdm import tqdm

    bar = tqdm(total=total, desc=desc, unit="run", file=sys.stderr, mininterval=0.5)
    return (lambda: bar.update(1)), bar.close


def tasks_for(draws: Sequence[Draw], controllers: Sequence[str]) -> list[Task]:
    return [Task(d.run, c, d.text, d.scenario.source) for d in draws for c in controllers]
