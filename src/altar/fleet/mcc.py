"""The fleet supervisor as a Mission Control Center: a sans-IO state machine for `altar fleet run`.

The shell holds one protocol connection per robot and feeds this machine what each robot says —
Pose statuses (where its centre is, how fast it goes), Guidance statuses (mode and flags), system
errors, a closed connection, a refused command — each with the time it happened (any monotonic
clock, seconds). `tick(t_s)` (10 Hz) answers with the protocol commands to send, in order per
robot: Add waypoint, Set mode 1, Abort. Nothing here reads a clock or touches a socket.

- **Start.** Once every robot has reported a position, the supervisor core (`Supervisor`) is
  built with them as the robots' starts. Robots are matched to the core's headland arcs by where
  they stand (nearest first), so the order of the `--robot` options does not matter.
- **Running.** Each tick steps the core with every robot's last reported position and speed and
  sends what it grants (waypoints appended to the robot's route, Set mode 1 on its first grant).
- **Down.** A robot whose link is lost (the connection closed, or no Guidance status for
  `status_timeout_s`), that reports a safety stop (system error 0x08 or Guidance bit3) or a restart
  (0x09) is down for good: the core reassigns its work. It is sent nothing more.
- **Endings.** Done (exit 0): the core says every robot that is up has driven all its work, and
  they all stand. Cannot be finished (3): every robot down, a robot that never reported a position
  within `pose_timeout_s`, or no robot advanced along its path for `stall_s` (robots waiting on
  each other; every robot is then sent Abort). Aborted (1): the operator's Abort, a command the
  robot refused, or a robot that left auto without a safety stop (an Abort or a manual drive from
  another MCC, e.g. the dashboard): every robot that is up is sent Abort.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from altar.field.plan import FieldPlan
from altar.fleet.supervisor import FleetParams, RobotState, Supervisor
from altar.fleet.work import ROW_TASK
from altar.geo import LocalFrame
from altar.protocol.codes import GuidanceFlag, Mode, SystemErrorCode, system_error_meaning
from altar.vehicle.params import VehicleParams

XY = tuple[float, float]

#: What a Send asks the robot.
OP_ADD = "add waypoint"
OP_AUTO = "set mode auto"
OP_ABORT = "abort"
#: System error 0x09: the runtime restarted (it stands in mode 2).
ROBOT_RESTARTED = 0x09

EXIT_DONE = 0
EXIT_ABORTED = 1
EXIT_UNFINISHED = 3


@dataclass(frozen=True, slots=True)
class Send:
    """One protocol command for one robot (lat/lon for Add waypoint)."""

    robot: str
    op: str
    lat_deg: float = 0.0
    lon_deg: float = 0.0


@dataclass(frozen=True, slots=True)
class FleetRunParams:
    """Thresholds of a fleet run (SI units)."""

    #: Every robot must report a position within this of the machine's start.
    pose_timeout_s: float = 20.0
    #: No Guidance status for this long: the robot's link is lost.
    status_timeout_s: float = 3.0
    #: After Set mode 1 is accepted, statuses sampled before it may still say mode 2.
    mode_grace_s: float = 1.5
    #: Done: the robots stand (|speed| below this) for standstill_s.
    standstill_mps: float = 0.02
    standstill_s: float = 0.5
    #: No robot advanced along its path for this long: the field cannot be finished.
    stall_s: float = 120.0
    #: A robot whose link is lost is taken to drive on this long (its own link timeout, 5 s
    #: by default, and a margin): the core keeps its claim while it may move.
    coast_s: float = 6.0

    def __post_init__(self) -> None:
        for name in (
            "pose_timeout_s",
            "status_timeout_s",
            "mode_grace_s",
            "standstill_mps",
            "standstill_s",
            "stall_s",
            "coast_s",
        ):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"{name} must be a positive number, got {v!r}")


@dataclass(frozen=True, slots=True)
class FleetEnding:
    code: int
    t_s: float
    message: str


@dataclass(frozen=True, slots=True)
class RobotReport:
    name: str
    #: Rows it drove to their end (a row cut round a stopped robot counts once, when one of its
    #: pieces is driven).
    rows: int
    #: Metres of its path driven.
    driven_m: float
    finished: bool
    #: Why it is down, or None.
    down: str | None
    waypoints_sent: int
    #: The plan's row ids behind `rows`.
    row_ids: frozenset[int] = frozenset()
    #: The route it was sent (local metres, the plan's frame) and each segment's kind (row,
    #: headland, turn, transit: what the field accounting calls working).
    sent: tuple[XY, ...] = ()
    sent_kinds: tuple[str, ...] = ()


@dataclass(slots=True)
class _Link:
    name: str
    last_status_s: float
    xy: XY | None = None
    v_mps: float = 0.0
    auto_sent: bool = False
    auto_at_s: float | None = None
    abort_sent: bool = False
    down: str | None = None
    last_error: int | None = None
    still_since_s: float | None = None
    waypoints: int = 0
    #: When its link was lost (nothing it reports counts from then).
    lost_s: float | None = None


class FleetMcc:
    """Feed it the robots' statuses and errors; call `tick` at 10 Hz and send what it returns."""

    def __init__(
        self,
        plan: FieldPlan,
        names: Sequence[str],
        vehicle: VehicleParams,
        frame: LocalFrame,
        params: FleetParams | None = None,
        run: FleetRunParams | None = None,
        speed_scale: float = 1.0,
        t_s: float = 0.0,
    ) -> None:
        if not names:
            raise ValueError("a fleet needs at least one robot")
        if len(set(names)) != len(names):
            raise ValueError(f"robot names must differ, got {list(names)!r}")
        self.plan = plan
        self.names = list(names)
        self.vehicle = vehicle
        self.frame = frame
        self.params = params if params is not None else FleetParams()
        self.run = run if run is not None else FleetRunParams()
        self.speed_scale = speed_scale
        self.started_s = t_s
        self.supervisor: Supervisor | None = None
        self.ending: FleetEnding | None = None
        self.steps = 0
        self.sends = 0
        self.finished_s: float | None = None
        self._links = {n: _Link(n, t_s) for n in self.names}
        self._abort_all = False
        self._progress_m = 0.0
        self._progress_s = t_s

    # --- inputs ---------------------------------------------------------------------------
    def pose(
        self, robot: str, t_s: float, lat_deg: float, lon_deg: float, speed_mps: float
    ) -> None:
        """A Pose status: the estimated centre of the vehicle and its speed."""
        link = self._links[robot]
        # A robot down by a failsafe still reports: the core sees it brake, then stand.
        if link.lost_s is not None or not (math.isfinite(lat_deg) and math.isfinite(lon_deg)):
            return
        link.xy = self.frame.to_local(lat_deg, lon_deg)
        link.v_mps = speed_mps if math.isfinite(speed_mps) else 0.0
        if abs(link.v_mps) < self.run.standstill_mps:
            if link.still_since_s is None:
                link.still_since_s = t_s
        else:
            link.still_since_s = None

    def guidance(self, robot: str, t_s: float, mode: int, flags: int) -> None:
        """A Guidance status (mode and flags)."""
        link = self._links[robot]
        if link.down is not None:
            return
        link.last_status_s = max(link.last_status_s, t_s)
        if not link.auto_sent:
            return  # before its first Set mode 1 (which clears a safety stop) nothing counts
        if flags & GuidanceFlag.SAFETY_STOP:
            self._down(link, t_s, self._failsafe_text(link))
            return
        grace = link.auto_at_s is not None and t_s - link.auto_at_s > self.run.mode_grace_s
        if mode != Mode.AUTO and grace and self.ending is None:
            self._end(
                EXIT_ABORTED,
                t_s,
                f"{robot} left auto (mode {mode}) without a safety stop: aborted, driven by "
                "hand or set by another MCC; the fleet is aborted",
            )

    def system_error(self, robot: str, t_s: float, code: int) -> None:
        link = self._links[robot]
        if link.down is not None:
            return
        if code == ROBOT_RESTARTED:
            if link.auto_sent:
                self._down(link, t_s, "restarted (system error 0x09), not resumed")
            return
        if code == SystemErrorCode.SAFETY_STOP:
            if link.auto_sent:
                self._down(link, t_s, self._failsafe_text(link))
            return
        link.last_error = code

    def link_lost(self, robot: str, t_s: float, reason: str) -> None:
        """The connection closed (or went silent): the robot is down for good."""
        link = self._links[robot]
        if link.lost_s is None:
            link.lost_s = t_s
        if link.down is None:
            self._down(link, t_s, f"link lost: {reason}")

    def auto_accepted(self, robot: str, t_s: float) -> None:
        """The robot accepted Set mode 1."""
        self._links[robot].auto_at_s = t_s

    def refused(self, robot: str, t_s: float, what: str) -> None:
        """The robot refused a command (`what` names it and the error code)."""
        self._end(EXIT_ABORTED, t_s, f"{robot}: {what}; the fleet is aborted")

    def operator_abort(self, t_s: float, why: str = "operator abort") -> None:
        self._end(EXIT_ABORTED, t_s, f"{why}: every robot was sent Abort")

    # --- the tick -------------------------------------------------------------------------
    def tick(self, t_s: float) -> list[Send]:
        """Time passes (10 Hz): the commands to send now, in order."""
        out: list[Send] = []
        if self.ending is None:
            self._watch_links(t_s)
        if self.ending is None:
            if self.supervisor is None:
                self._try_start(t_s)
            if self.supervisor is not None and self.ending is None:
                out += self._step(t_s)
        if self._abort_all:
            for link in self._links.values():
                if link.down is None and not link.abort_sent:
                    link.abort_sent = True
                    out.append(Send(link.name, OP_ABORT))
        self.sends += len(out)
        return out

    def _watch_links(self, t_s: float) -> None:
        for link in self._links.values():
            silent = t_s - link.last_status_s
            if link.down is None and silent > self.run.status_timeout_s:
                self.link_lost(link.name, t_s, f"no Guidance status for {silent:.1f} s")
            if link.lost_s is not None and t_s - link.lost_s > self.run.coast_s:
                # Unseen since: it has stopped by now (the robot's own link timeout), where
                # it was last seen or further along its grant (see docs/fleet.md).
                link.v_mps = 0.0

    def _try_start(self, t_s: float) -> None:
        down = [ln for ln in self._links.values() if ln.down is not None]
        if down:
            ln = down[0]
            self._end(EXIT_UNFINISHED, t_s, f"{ln.name} is down before the start: {ln.down}")
            return
        missing = [ln.name for ln in self._links.values() if ln.xy is None]
        if missing:
            if t_s - self.started_s > self.run.pose_timeout_s:
                self._end(
                    EXIT_UNFINISHED,
                    t_s,
                    f"{', '.join(missing)} reported no position within "
                    f"{self.run.pose_timeout_s:g} s",
                    abort=False,
                )
            return
        self.supervisor = self._build()
        self._progress_s = t_s

    def _build(self) -> Supervisor:
        """The core, with each robot put on the headland arc whose start is nearest to it."""
        probe = Supervisor(self.plan, self.names, self.vehicle, self.params, None, self.speed_scale)
        n = len(self.names)
        where = {n_: self._links[n_].xy for n_ in self.names}
        pairs = sorted(
            (math.dist(where[name] or (0.0, 0.0), probe.default_start(k)), k, name)
            for k in range(n)
            for name in self.names
        )
        slot: dict[int, str] = {}
        placed: set[str] = set()
        for _, k, name in pairs:
            if k in slot or name in placed:
                continue
            slot[k] = name
            placed.add(name)
        order = [slot[k] for k in range(n)]
        starts: list[XY | None] = [where[name] for name in order]
        return Supervisor(self.plan, order, self.vehicle, self.params, starts, self.speed_scale)

    def _step(self, t_s: float) -> list[Send]:
        sup = self.supervisor
        assert sup is not None
        states = {}
        for name, link in self._links.items():
            assert link.xy is not None
            states[name] = RobotState(link.xy[0], link.xy[1], link.v_mps, link.down is not None)
        cmds = sup.step(t_s, states)
        self.steps += 1
        out: list[Send] = []
        for cmd in cmds:
            link = self._links[cmd.robot]
            if cmd.abort or link.down is not None:
                continue
            for x, y in cmd.append:
                lat, lon = self.frame.to_latlon(x, y)
                out.append(Send(cmd.robot, OP_ADD, lat, lon))
                link.waypoints += 1
            if cmd.auto and not link.auto_sent:
                link.auto_sent = True
                out.append(Send(cmd.robot, OP_AUTO))
        driven = sum(r.s for r in sup.robots.values())
        if driven > self._progress_m + 0.5:
            self._progress_m, self._progress_s = driven, t_s
        up = [ln for ln in self._links.values() if ln.down is None]
        if not up:
            why = "; ".join(f"{ln.name} {ln.down}" for ln in self._links.values())
            self._end(EXIT_UNFINISHED, t_s, f"every robot is down: {why}", abort=False)
        elif sup.finished:
            standing = all(
                ln.still_since_s is not None and t_s - ln.still_since_s >= self.run.standstill_s
                for ln in up
            )
            if self.finished_s is None:
                self.finished_s = t_s
            if standing:
                self._end(EXIT_DONE, t_s, self._done_text(t_s), abort=False)
        elif t_s - self._progress_s > self.run.stall_s:
            self._end(
                EXIT_UNFINISHED,
                t_s,
                f"no robot advanced along its path for {self.run.stall_s:g} s (robots waiting "
                "on each other, or held where they cannot pass); every robot was sent Abort",
            )
        return out

    # --- outputs --------------------------------------------------------------------------
    def robots(self) -> list[RobotReport]:
        """Per robot, in the order given: rows done, path driven, finished, why down."""
        sup = self.supervisor
        out = []
        for name in self.names:
            link = self._links[name]
            ids: frozenset[int] = frozenset()
            driven, done = 0.0, False
            sent: tuple[XY, ...] = ()
            kinds: tuple[str, ...] = ()
            if sup is not None:
                r = sup.robots[name]
                sent = tuple(r.path.points[: r.sent])
                kinds = tuple(r.path.kinds[: max(r.sent - 1, 0)])
                cum = r.path.cum
                ids = frozenset(
                    t.id
                    for t, _, i1 in r.spans
                    if t.kind == ROW_TASK and cum[min(i1, len(cum) - 1)] <= r.s + 0.5
                )
                driven, done = r.s, r.done
            out.append(
                RobotReport(
                    name, len(ids), driven, done, link.down, link.waypoints, ids, sent, kinds
                )
            )
        return out

    @property
    def rows_total(self) -> int:
        return len(self.plan.rows)

    def rows_done(self, reports: Sequence[RobotReport] | None = None) -> int:
        """The plan's rows driven, by any robot (each once)."""
        rep = self.robots() if reports is None else reports
        return len(frozenset().union(*(r.row_ids for r in rep)))

    def progress_line(self, t_s: float) -> str:
        """One line for stderr: time, rows done, each robot's state."""
        rep = self.robots()
        rows = self.rows_done(rep)
        parts = []
        for r in rep:
            state = "down" if r.down else ("done" if r.finished else f"{r.driven_m:.0f} m")
            parts.append(f"{r.name} {r.rows} rows {state}")
        head = f"t = {t_s - self.started_s:.0f} s: rows {rows}/{self.rows_total}"
        if self.supervisor is None:
            waiting = [ln.name for ln in self._links.values() if ln.xy is None]
            return f"{head}; waiting for the position of {', '.join(waiting)}"
        holds, _ = self.supervisor.holds()
        return f"{head}; " + ", ".join(parts) + f"; holds {holds}"

    # --- internals ------------------------------------------------------------------------
    def _failsafe_text(self, link: _Link) -> str:
        if link.last_error is not None:
            c = link.last_error
            return f"failsafe stop (0x{c:02X} {system_error_meaning(c)}, then 0x08)"
        return "failsafe stop (0x08)"

    def _down(self, link: _Link, t_s: float, why: str) -> None:
        link.down = why
        # It stands where it was last seen; the core keeps clear of it and reassigns its work.
        if link.xy is None:
            link.xy = (math.nan, math.nan)

    def _done_text(self, t_s: float) -> str:
        rep = self.robots()
        down = [r.name for r in rep if r.down]
        sup = self.supervisor
        assert sup is not None
        text = (
            f"field done in {t_s - self.started_s:.1f} s: {self.rows_done(rep)}/"
            f"{self.rows_total} rows by {len(rep) - len(down)} robots"
        )
        if down:
            text += f" ({', '.join(down)} down; {sup.reassigned_rows} rows reassigned)"
        return text

    def _end(self, code: int, t_s: float, message: str, *, abort: bool = True) -> None:
        if self.ending is not None:
            return
        self.ending = FleetEnding(code, t_s, message)
        if abort:
            if self.supervisor is not None:
                self.supervisor.abort()
            self._abort_all = True


__all__ = [
    "EXIT_ABORTED",
    "EXIT_DONE",
    "EXIT_UNFINISHED",
    "OP_ABORT",
    "OP_ADD",
    "OP_AUTO",
    "FleetEnding",
    "FleetMcc",
    "FleetRunParams",
    "RobotReport",
    "Send",
]
