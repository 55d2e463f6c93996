"""`make soak`: the simulated `altar robot` at time-scale 5 for 2 robot-hours under 10 MCC clients
at 20 Hz (the route looped by Clear + resend, periodic faults), then 50 SIGKILLs at random moments
(altar.mission.killtest). Prints the tables and writes them into docs/soak.md.

    python -m bench.soak                      # what `make soak` runs (about 30 min)
    python -m bench.soak --robot-hours 0.1 --kills 5 --no-docs
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import io
import signal
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

from altar.mission.killtest import KillTestReport, median, moments_line, run_kill_test
from altar.runtime.soak import SoakOptions, SoakReport, run_soak
from bench.table import print_table

DOC = Path(__file__).resolve().parents[1] / "docs" / "soak.md"
KILL_SEED = 16


def soak_tables(r: SoakReport) -> None:
    o = r.options
    mb = 1e6
    w, e, p = r.after_warmup, r.end, r.peak
    assert w is not None and e is not None and p is not None and r.before and r.after
    print_table(
        f"Soak: {r.robot_s / 3600:.2f} robot-hours at time-scale {o.time_scale:g} "
        f"({r.wall_s / 60:.1f} wall min), {o.clients} MCC clients at {o.hz:g} Hz",
        ["figure", "value", "limit"],
        [
            ["memory after warm-up (MB RSS)", w.rss_bytes / mb, ""],
            ["memory at the end (MB RSS)", e.rss_bytes / mb, ""],
            ["memory growth after warm-up (%)", 100 * r.memory_growth, "≤ 5"],
            ["control cycles", r.cycles, ""],
            ["overruns (a cycle later than its period)", r.overruns, ""],
            ["overruns (%)", 100 * r.overruns / max(r.cycles, 1), ""],
            ["cycle latency p50 (wall ms)", r.latency_ms[0], ""],
            ["cycle latency p99 (wall ms)", r.latency_ms[1], ""],
            ["cycle latency p99.9 (wall ms)", r.latency_ms[2], ""],
            ["cycle latency max (wall ms)", r.latency_ms[3], ""],
            ["cycle start lateness p99.9 (wall ms)", r.lateness_ms[2], ""],
            ["control period (wall ms)", 50.0 / o.time_scale, ""],
        ],
    )
    print()
    b, a = r.before, r.after
    print_table(
        "Soak: resources before the clients, at their peak, and after they left",
        ["resource", "before", "peak", "after", "leaked"],
        [
            ["asyncio tasks", b.tasks, p.tasks, a.tasks, max(0, a.tasks - b.tasks)],
            ["file descriptors", b.fds, p.fds, a.fds, max(0, a.fds - b.fds)],
            ["sockets", b.sockets, p.sockets, a.sockets, max(0, a.sockets - b.sockets)],
        ],
    )
    print()
    c = r.clients
    errors = c.get("system_errors", {})
    assert isinstance(errors, dict)
    print_table(
        "Soak: what the MCC clients saw",
        ["count", "value"],
        [
            ["statuses received", c.get("statuses", 0)],
            ["route loops (Clear + resend)", c.get("route_loops", 0)],
            ["faults scheduled (GPS and compass outages)", r.faults],
            ["failsafe stops resumed by auto", c.get("resumed_after_stop", 0)],
            ["system errors", ", ".join(f"{k} ×{v}" for k, v in sorted(errors.items()))],
            ["reconnections", c.get("reconnects", 0)],
            ["clients lost", c.get("lost", 0)],
        ],
    )


def kill_table(r: KillTestReport, seed: int) -> None:
    print_table(
        f"Crash test: SIGKILL at {r.kills} seeded random moments (seed {seed})",
        ["figure", "value"],
        [
            ["kills", r.kills],
            ["restarts checked (0x09, mode 2, standing, route, cursor)", r.restarts_checked],
            ["what the kills interrupted", moments_line(r)],
            ["segments driven across the kills", r.segments_driven],
            ["truncated state: previous copy, 0x09; no copy: exit 2", r.garbled_checked],
            ["kills that waited for a segment change in vain", len(r.no_segment_change)],
            ["  system errors of the stops before them", str(r.no_segment_change)[:60]],
            ["start to MCC port open, median (wall s)", median(r.start_s)],
            ["start to MCC port open, max (wall s)", max(r.start_s)],
        ],
    )


def write_doc(block: str, text: str) -> None:
    """Replace the tables between the block's markers in docs/soak.md."""
    begin, end = f"<!-- {block} tables: bench/soak.py writes below -->", f"<!-- end of {block} -->"
    doc = DOC.read_text(encoding="utf-8")
    head, _, rest = doc.partition(begin)
    _, _, tail = rest.partition(end)
    DOC.write_text(f"{head}{begin}\n```\n{text}```\n{end}{tail}", encoding="utf-8")


def _captured(fn: Callable[[], None]) -> str:
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        fn()
    return out.getvalue()


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--robot-hours", type=float, default=2.0)
    p.add_argument("--time-scale", type=float, default=5.0)
    p.add_argument("--clients", type=int, default=10)
    p.add_argument("--kills", type=int, default=50)
    p.add_argument("--seed", type=int, default=KILL_SEED)
    p.add_argument("--only", choices=("soak", "kills"), help="run one of the two")
    p.add_argument("--no-docs", action="store_true", help="do not rewrite docs/soak.md")
    a = p.parse_args(argv)
    options = SoakOptions(
        robot_s=a.robot_hours * 3600.0, time_scale=a.time_scale, clients=a.clients
    )

    def progress(line: str) -> None:
        print(line, file=sys.stderr, flush=True)

    def interrupted(signum: int, frame: object) -> None:
        raise KeyboardInterrupt  # so the harnesses stop their world and robot processes

    signal.signal(signal.SIGTERM, interrupted)

    ok = True
    if a.only != "kills":
        soak = asyncio.run(run_soak(options, progress))
        text = _captured(lambda: soak_tables(soak))
        print(text)
        if not a.no_docs:
            write_doc("soak", text)
        ok = soak.memory_growth <= 0.05 and not any(v != 0 for v in soak.leaked.values())
    if a.only != "soak":
        with tempfile.TemporaryDirectory(prefix="altar-kill-") as d:
            kills = asyncio.run(run_kill_test(Path(d), a.kills, a.seed, progress))
        text = _captured(lambda: kill_table(kills, a.seed))
        print(text, end="")
        if not a.no_docs:
            write_doc("kill", text)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
