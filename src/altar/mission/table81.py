"""Table 8.1 of the acceptance test, from the robots' TRUE trajectories (metrics of simulation.md).

One status column per controller, so the worksheets' helmsman and `default` read side by side.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from altar.geo import LocalFrame
from altar.mission.records import SUBSCRIPTIONS, TestRecord
from altar.protocol import SensorId
from altar.sim.metrics import MODE_AUTO, log_safety_stop, score
from altar.sim.run import AimSample, SimResult
from altar.sim.scenario import Scenario
from altar.sim.trajectory import Trajectory

TITLE = "Table 8.1. Status on requirement after tests (measured, simulated robots over TCP)"


@dataclass(frozen=True, slots=True)
class Requirement:
    req: str
    description: str
    fulfilled: bool
    measured: tuple[str, ...]


def auto_part(tr: Trajectory) -> Trajectory:
    """The rows logged in auto (mode 1): what r.1–r.3 are judged on."""
    idx = [i for i, m in enumerate(tr.mode) if m == MODE_AUTO]
    out = Trajectory()
    if not idx:
        return out
    for i in range(idx[0], idx[-1] + 1):
        out.append(
            tr.t[i],
            tr.x[i],
            tr.y[i],
            tr.heading[i],
            tr.v[i],
            tr.omega[i],
            tr.v_left[i],
            tr.v_right[i],
            tr.segment[i],
            tr.mode[i],
        )
    return out


def antenna_track(tr: Trajectory, antenna_m: tuple[float, float]) -> Trajectory:
    """The GPS antenna's true track (the lever arm applied to the centre's pose)."""
    ax, ay = antenna_m
    ant = Trajectory()
    for i in range(len(tr)):
        c, s = math.cos(tr.heading[i]), math.sin(tr.heading[i])
        ant.append(
            tr.t[i],
            tr.x[i] + c * ax - s * ay,
            tr.y[i] + s * ax + c * ay,
            tr.heading[i],
            tr.v[i],
            tr.omega[i],
            tr.v_left[i],
            tr.v_right[i],
            tr.segment[i],
            tr.mode[i],
        )
    return ant


def evaluate(record: TestRecord, log: Path, figures: Path) -> None:
    """Score the true trajectory's auto part against the route actually sent; write figures."""
    from altar.sim.plots import write_plots

    frame = LocalFrame.at(*record.scenario.origin)
    route = [frame.to_local(lat, lon) for lat, lon in record.waypoints_sent]
    full = Trajectory.read_csv(log)
    tr = auto_part(full)
    if len(tr) == 0 or len(route) < 2:
        record.notes.append("no auto run was logged")
        return
    # The auto part ends at the last auto row: a failsafe's switch to mode 2 shows in the whole log.
    origin = record.scenario.origin
    scoring = score(tr, route, math.inf, origin=origin, safety_stop=log_safety_stop(full))
    record.metrics = scoring.metrics
    # r.1 as the worksheets measured it too, at the GPS antenna — meaningful where the robot
    # steers (and the MCC logged positions) by the antenna: the worksheets' pass-through chain.
    if record.antenna_steered:
        ant = score(antenna_track(tr, record.scenario.sensors.gps_antenna_m), route, math.inf)
        value = ant.metrics.get("max_xte_m")
        record.antenna_max_xte_m = float(value) if isinstance(value, int | float) else None
    t_start = tr.t[0]
    wall0 = record.view.first_wall.get("aim", 0.0)
    aims = []
    for t_wall, lat, lon in record.view.aims:
        x, y = frame.to_local(lat, lon)
        aims.append(AimSample(t_start + (t_wall - wall0), x, y, 0.0, 0.0, -1))
    sc = Scenario(
        name=f"acceptance {record.name}",
        origin=origin,
        waypoints=tuple(route),
        start=record.scenario.start,
        controller=record.controller or record.scenario.controller,
        source=record.scenario.source,
    )
    write_plots(SimResult(sc, sc.controller, tr, aims), scoring, figures)


def _mm(v: object) -> str:
    return "n/a" if not isinstance(v, int | float) else f"{v * 1000:.0f} mm"


def _num(m: dict[str, object], key: str) -> float:
    v = m.get(key)
    return float(v) if isinstance(v, int | float) else math.inf


def _unacquired(m: dict[str, object]) -> str:
    segs = m.get("segments")
    missed = [
        str(s["segment"] + 1)
        for s in (segs if isinstance(segs, list) else [])
        if isinstance(s, dict) and not s.get("acquired") and not s.get("skipped")
    ]
    return (
        f" (segment {', '.join(missed)} never within 55 mm: all its samples count)"
        if missed
        else ""
    )


def _r1(t: TestRecord, label: str, note: str) -> str:
    m = t.metrics
    line = f"{label}: {_mm(m.get('max_xte_m'))} at the true centre{_unacquired(m)}"
    line += f", settled {_mm(m.get('settled_max_xte_m'))}"
    if t.antenna_steered:
        line += f", {_mm(t.antenna_max_xte_m)} at the GPS antenna{note}"
    if m.get("safety_stop"):
        line += ", STOPPED by a failsafe"
    return line


def requirements(t1: TestRecord, t2: TestRecord, time_scale: float) -> list[Requirement]:
    """Appendix B's six requirements, judged on one controller's two tests."""
    m1, m2 = t1.metrics, t2.metrics
    r1 = max(_num(m1, "max_xte_m"), _num(m2, "max_xte_m"))
    r2 = max(_num(m1, "stop_error_m"), _num(m2, "stop_error_m"))
    rev = _num(m1, "wheel_reversals") + _num(m2, "wheel_reversals")
    same = (
        t1.waypoints_read_back == t1.waypoints_sent and t2.waypoints_read_back == t2.waypoints_sent
    )
    c1 = same and t1.read_back_after_clear == 0 and t2.read_back_after_clear == 0
    c2 = all(t1.view.counts[s] > 0 for s in ("gps", "battery", "differential"))
    rates = []
    c3 = True
    for s, sid in (
        ("gps", SensorId.GPS),
        ("battery", SensorId.BATTERY),
        ("differential", SensorId.DIFFERENTIAL),
    ):
        v = t1.view
        span = v.last_wall.get(s, 0.0) - v.first_wall.get(s, 0.0)
        hz = (v.counts[s] - 1) / (span * time_scale) if span > 0 else 0.0
        want = SUBSCRIPTIONS[sid]
        rates.append(f"{s} {v.counts[s]} statuses at {hz:.2f} Hz robot time (asked {want:g} Hz)")
        c3 = c3 and abs(hz - want) <= 0.1 * want
    return [
        Requirement(
            "r.1",
            "Deviate less than 55 mm from line segment.",
            r1 <= 0.055,
            (_r1(t1, "test 1", " (where 8.2 measured it)"), _r1(t2, "test 2", "")),
        ),
        Requirement(
            "r.2",
            "Drive to waypoint and stop within 55 mm of it.",
            r2 <= 0.055,
            (
                f"stop distance of the true centre: test 1 {_mm(m1.get('stop_error_m'))}, "
                f"test 2 {_mm(m2.get('stop_error_m'))}",
            ),
        ),
        Requirement(
            "r.3",
            "Wheels must not turn opposite of each other.",
            rev == 0,
            (
                f"reversal episodes in auto: test 1 {m1.get('wheel_reversals', 'n/a')}, "
                f"test 2 {m2.get('wheel_reversals', 'n/a')}",
            ),
        ),
        Requirement(
            "c.1",
            "Send, add and remove waypoints using WiFi.",
            c1,
            (
                f"sent {len(t1.waypoints_sent)} + {len(t2.waypoints_sent)} waypoints, "
                f"read back identical: {'yes' if same else 'NO'}; left after clear: "
                f"{t1.read_back_after_clear} and {t2.read_back_after_clear}",
            ),
        ),
        Requirement(
            "c.2",
            "Get data from internal and external mounted sensors.",
            c2,
            (
                f"test 1: GPS (external) {t1.view.counts['gps']}, Battery "
                f"{t1.view.counts['battery']} and Differential {t1.view.counts['differential']} "
                "(internal) statuses",
            ),
        ),
        Requirement("c.3", "Return data periodic.", c3, tuple(rates)),
    ]


def status(fulfilled: bool) -> str:
    return "Fulfilled" if fulfilled else "Not fulfilled"


def format_table(columns: dict[str, list[Requirement]]) -> str:
    """Table 8.1 with one status column per controller; the measured figures under each row,
    labelled by controller when there are several."""
    names = list(columns)
    first = columns[names[0]]
    width = max(len(r.description) for r in first)
    col = max(len("Not fulfilled"), *(len(n) for n in names)) + 2
    lines = [TITLE, ""]
    head = f"{'req':<5}{'short description':<{width + 2}}" + "".join(f"{n:<{col}}" for n in names)
    lines.append(head.rstrip())
    lines.append("-" * (5 + width + 2 + col * len(names)))
    for k, row in enumerate(first):
        cells = "".join(f"{status(columns[n][k].fulfilled):<{col}}" for n in names)
        lines.append(f"{row.req:<5}{row.description:<{width + 2}}{cells}".rstrip())
        for n in names:
            prefix = f"{n}, " if len(names) > 1 else ""
            lines += [f"     {prefix}{m}" for m in columns[n][k].measured]
    return "\n".join(lines)
