"""Kill `altar robot` (SIGKILL) at 5 seeded random moments while `altar world` keeps running in a
process of its own; every restart keeps the route and cursor, stands in mode 2 with 0x09, and
resumes from the kept cursor when set to auto (altar.mission.killtest; `make soak` runs 50)."""

from __future__ import annotations

import asyncio

from altar.mission.killtest import run_kill_test

SEED = 16


def test_five_kills_at_random_moments_keep_the_mission(tmp_path):
    moments: list[str] = []
    report = asyncio.run(run_kill_test(tmp_path, kills=5, seed=SEED, progress=moments.append))
    assert report.kills == 5 and report.restarts_checked == 5, moments
    # Some kills follow a segment change: kept cursors past the first segment were checked.
    assert any(cursor > 0 for _, cursor in report.kept), report
    assert sum(report.moments.values()) == 5
    # Then a truncated state file: the previous good copy, 0x09, a log line; none: exit 2.
    assert report.garbled_checked
