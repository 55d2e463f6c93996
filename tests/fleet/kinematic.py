"""An ideal team for the supervisor's tests: each robot follows its granted waypoints exactly at
a fixed speed and stops at the last one (no dynamics: the supervisor's logic alone)."""

from __future__ import annotations

import math
from collections.abc import Sequence

from altar.fleet.path import advance_along
from altar.fleet.supervisor import RobotState, Supervisor

XY = tuple[float, float]


class IdealRobot:
    def __init__(self, start: XY, speed_mps: float) -> None:
        self.pos = start
        self.route: list[XY] = []
        self.cursor = 0
        self.speed = speed_mps
        self.v = 0.0
        self.down = False
        self.aborted = False

    def step(self, dt: float) -> None:
        if self.down or self.aborted:
            self.v = 0.0
            return
        self.pos, self.cursor, moved = advance_along(
            self.pos, self.route, self.cursor, self.speed * dt
        )
        self.v = moved / dt


def run_team(
    sup: Supervisor,
    names: Sequence[str],
    starts: Sequence[XY],
    *,
    speed_mps: float = 2.0,
    dt: float = 0.2,
    fail: dict[str, float] | None = None,
    limit_s: float = 20_000.0,
    coast_s: float = 0.0,
) -> dict[str, object]:
    """`fail`: robots stopped for good at the given times; reported down from then on, they
    drive on along their route for `coast_s` first (a failsafe's braking, a link lost)."""
    robots = {n: IdealRobot(s, speed_mps) for n, s in zip(names, starts, strict=True)}
    fail = fail or {}
    t = 0.0
    min_sep = math.inf
    while t < limit_s:
        for n, when in fail.items():
            if t >= when + coast_s:
                robots[n].down = True
        states = {
            n: RobotState(r.pos[0], r.pos[1], r.v, r.down or t >= fail.get(n, math.inf))
            for n, r in robots.items()
        }
        for c in sup.step(t, states):
            r = robots[c.robot]
            r.route += list(c.append)
            if c.abort:
                r.aborted = True
        if sup.finished:
            break
        for r in robots.values():
            r.step(dt)
        ps = [r.pos for r in robots.values()]
        for i in range(len(ps)):
            for j in range(i + 1, len(ps)):
                min_sep = min(min_sep, math.dist(ps[i], ps[j]))
        t += dt
    return {"time_s": t, "min_sep": min_sep, "finished": sup.finished, "robots": robots}
