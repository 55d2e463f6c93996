"""`make soak`'s 60 s sample: the simulated robot under 10 MCC clients at 20 Hz, the route looped
by Clear + resend, faults every 100 robot seconds. Asserts what does not depend on the machine's
speed: no task, descriptor or socket left once the clients are gone, and memory bounded."""

from __future__ import annotations

import asyncio

from altar.runtime.soak import SoakOptions, run_soak


def test_sixty_seconds_under_load_leak_nothing():
    options = SoakOptions(robot_s=300.0, fault_period_s=100.0, sample_wall_s=2.0)
    r = asyncio.run(run_soak(options))
    assert r.before is not None and r.after is not None and r.peak is not None
    assert r.leaked["fds"] == 0 and r.leaked["sockets"] == 0, (r.before, r.after)
    assert r.leaked["tasks"] == 0, (r.before, r.after)
    # While connected: one socket per client (and one more while one reconnects), no more.
    assert r.peak.sockets <= r.before.sockets + options.clients + 1
    assert r.memory_growth <= 0.05, r.memory_growth
    # It really ran: statuses flowed, the route looped, a fault stopped it and auto resumed.
    c = r.clients
    assert c["lost"] == 0 and c["statuses"] > 10_000, c
    assert c["route_loops"] >= 1 and c["resumed_after_stop"] >= 1, c
    assert c["system_errors"].get("0x03", 0) >= 1, c
