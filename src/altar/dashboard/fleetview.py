"""The dashboard's fleet view as plain data: which robot, its colour, its row in the list, its
coverage, and the fleet Abort's answer. No I/O; the page only draws what comes out of here.

A dashboard always drives a fleet, of one robot when `altar dashboard --robot HOST:PORT` is used
alone. Every per-robot message to the page carries `robot_id` (the robot's name); the page's
robot commands carry it back (`resolve_target`).

Coverage is painted per robot: each robot sweeps the plan's width along its own working poses,
in its colour. Which of a robot's segments are working: the plan's kinds when the robot holds the
whole plan's route (as the single-robot view did); else, when some of its segments lie along the
plan's rows or headland passes (a share of the plan, as `altar fleet run` sends), exactly those;
else (a route unrelated to the plan) every segment. The protocol carries no segment kinds, so a
transit the supervisor sends along a worked row or pass (to park, or round the innermost pass)
counts as work too: it paints ground already covered, so the team's figure does not change.
"""

from __future__ import annotations

import colorsys
import math
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely
from shapely.geometry import Polygon
from shapely.geometry.base import BaseGeometry

from altar.dashboard.fieldview import SAME_ROUTE_M, Coverage
from altar.field.coverage import cover_union
from altar.field.plan import WORKING_KINDS, FieldPlan

XY = tuple[float, float]

#: Distinct on the map's light background and apart from the route (blue) and alarms (red); the
#: first is the single-robot dashboard's green.
PALETTE = (
    "#16a34a",
    "#7c3aed",
    "#0891b2",
    "#db2777",
    "#a16207",
    "#4338ca",
    "#0d9488",
    "#57534e",
)
#: How far (m) a robot's segment may be from a plan segment and still lie along it: the
#: supervisor cuts the plan's own polylines, and lat/lon f64 brings the points back to < 1 mm.
ON_PLAN_M = 2 * SAME_ROUTE_M
_NAME = re.compile(r"[A-Za-z0-9_-]{1,32}")


def robot_colour(index: int) -> str:
    """The colour of the `index`-th robot (0-based): the palette, then golden-angle hues."""
    if index < 0:
        raise ValueError(f"robot index must be >= 0, got {index!r}")
    if index < len(PALETTE):
        return PALETTE[index]
    hue = (index * 0.618033988749895) % 1.0
    r, g, b = colorsys.hls_to_rgb(hue, 0.38, 0.75)
    return f"#{round(r * 255):02x}{round(g * 255):02x}{round(b * 255):02x}"


@dataclass(frozen=True, slots=True)
class RobotSpec:
    """One robot of the dashboard: its name and MCC address."""

    name: str
    host: str
    port: int

    @property
    def address(self) -> str:
        return f"[{self.host}]:{self.port}" if ":" in self.host else f"{self.host}:{self.port}"


def parse_robot(text: str) -> RobotSpec:
    """`NAME=HOST:PORT`, or `HOST:PORT` (named after its address); ValueError naming `text`."""
    name, sep, address = text.partition("=")
    if not sep:
        name, address = "", text
    host, colon, port = address.rpartition(":")
    if not colon or not host or not port.isdigit() or not 0 < int(port) <= 65535:
        raise ValueError(f"--robot {text!r} is not HOST:PORT or NAME=HOST:PORT")
    host = host.strip("[]")
    if sep and not _NAME.fullmatch(name):
        raise ValueError(f"--robot {text!r}: the name must be 1–32 letters, digits, - and _")
    return RobotSpec(name or f"{host}:{port}", host, int(port))


def check_fleet(specs: Sequence[RobotSpec]) -> None:
    """ValueError when there is no robot, or two share a name."""
    if not specs:
        raise ValueError("--robot: at least one robot is needed")
    seen: set[str] = set()
    for s in specs:
        if s.name in seen:
            raise ValueError(f"--robot: the name {s.name!r} is given twice")
        seen.add(s.name)


def resolve_target(msg: dict[str, Any], names: Sequence[str]) -> str:
    """The robot a page command is for: its `robot_id`, or the only robot; ValueError else."""
    rid = msg.get("robot_id")
    if rid is None:
        if len(names) == 1:
            return names[0]
        raise ValueError(f"which robot? the command names none (robots: {', '.join(names)})")
    if not isinstance(rid, str) or rid not in names:
        raise ValueError(f"no robot {rid!r} here (robots: {', '.join(names)})")
    return rid


# -------------------------------------------------------------------- the robot list
@dataclass(frozen=True, slots=True)
class RobotError:
    code: int
    meaning: str
    t_unix_s: float


class ErrorTally:
    """A robot's system errors: how many, and the latest few."""

    def __init__(self, keep: int = 5) -> None:
        self.count = 0
        self.latest: list[RobotError] = []
        self._keep = keep

    def add(self, code: int, meaning: str, t_unix_s: float) -> None:
        self.count += 1
        self.latest = [*self.latest, RobotError(code, meaning, t_unix_s)][-self._keep :]


def robot_state(guidance: dict[str, Any] | None) -> str:
    """One phrase for the list's State column, from a telemetry message's `guidance`."""
    if guidance is None:
        return "no status yet"
    if guidance["safety_stop"]:
        return "SAFETY STOP"
    if guidance["route_complete"]:
        return "route complete"
    if guidance["route_active"] and guidance["mode_name"] == "auto":
        seg = guidance["segment"]
        return "driving" if seg is None else f"driving segment {seg + 1}"
    if guidance["mode_name"] == "calibrate":
        return "calibrating"
    return "standing by"


def robot_row(
    spec: RobotSpec,
    colour: str,
    link: dict[str, Any],
    live: dict[str, Any],
    errors: ErrorTally,
    route_points: int,
    covered_m2: float | None,
) -> dict[str, Any]:
    """One row of the robot list, from the link's and the telemetry's page messages."""
    g = live.get("guidance")
    last = errors.latest[-1] if errors.latest else None
    return {
        "robot_id": spec.name,
        "colour": colour,
        "address": spec.address,
        "link": link["state"],
        "link_reason": link.get("reason", ""),
        "mode": None if g is None else g["mode_name"],
        "holds_control": None if g is None else g["holds_control"],
        "state": robot_state(g) if link["state"] == "connected" else "–",
        "route_points": route_points,
        "errors": errors.count,
        "last_error": None if last is None else f"{last.meaning} (0x{last.code:02X})",
        "covered_m2": None if covered_m2 is None else round(covered_m2, 1),
    }


def robots_message(rows: Iterable[dict[str, Any]]) -> dict[str, Any]:
    return {"type": "robots", "robots": list(rows)}


def fleet_abort_reply(results: Sequence[tuple[str, dict[str, Any]]]) -> dict[str, Any]:
    """The fleet Abort's answer from each robot's own reply: ok only when every robot accepted."""
    per_robot = [
        {"robot_id": name, "ok": bool(r.get("ok")), "text": str(r.get("text", ""))}
        for name, r in results
    ]
    refused = [p for p in per_robot if not p["ok"]]
    if not refused:
        text = (
            "accepted"
            if len(per_robot) == 1
            else f"accepted by all {len(per_robot)} robots ({', '.join(r for r, _ in results)})"
        )
    else:
        text = "NOT accepted by " + "; ".join(f"{p['robot_id']}: {p['text']}" for p in refused)
        n_ok = len(per_robot) - len(refused)
        if n_ok:
            text += f" (accepted by {n_ok} of {len(per_robot)})"
    return {
        "type": "reply",
        "cmd": "fleet_abort",
        "ok": not refused,
        "text": text,
        "per_robot": per_robot,
    }


# -------------------------------------------------------------------- coverage by robot
def working_mask(route_xy: Sequence[XY | None], plan: FieldPlan) -> tuple[bool, ...]:
    """Per segment of a robot's route (map metres): is it work? See the module docstring.

    A segment lies on a plan segment when both its ends are within `ON_PLAN_M` of that plan
    segment's line and its midpoint within `ON_PLAN_M` of the segment itself: the supervisor
    cuts the plan's rows and passes at hold points and runs them on past their ends."""
    n = max(0, len(route_xy) - 1)
    if len(route_xy) == len(plan.waypoints) and all(
        p is not None and math.dist(p, q) <= SAME_ROUTE_M
        for p, q in zip(route_xy, plan.waypoints, strict=True)
    ):
        return tuple(k in WORKING_KINDS for k in plan.kinds)
    if n == 0:
        return ()
    wp = np.asarray(plan.waypoints, dtype=float)
    working = np.array([i for i, k in enumerate(plan.kinds) if k in WORKING_KINDS], dtype=int)
    if len(working) == 0 or any(p is None for p in route_xy):
        return (True,) * n
    a, b = wp[working], wp[working + 1]
    # An array of lines for an array of coordinate pairs (shapely's stubs say "or one line").
    lines: Any = shapely.linestrings(np.stack([a, b], axis=1))
    tree = shapely.STRtree(lines)
    pts = np.asarray(route_xy, dtype=float)
    p, q = pts[:-1], pts[1:]
    hits = tree.query(shapely.points((p + q) / 2.0), predicate="dwithin", distance=ON_PLAN_M)
    seg, line = hits[0], hits[1]
    d = b[line] - a[line]
    length = np.hypot(d[:, 0], d[:, 1])
    ok = length > 0.0

    def off_line(x: Any) -> Any:
        r = x[seg] - a[line]
        return np.abs(r[:, 0] * d[:, 1] - r[:, 1] * d[:, 0]) / np.where(ok, length, 1.0)

    along = ok & (off_line(p) <= ON_PLAN_M) & (off_line(q) <= ON_PLAN_M)
    moving = np.hypot(*(q - p).T) > 1e-6
    flags = np.zeros(n, dtype=bool)
    flags[seg[along]] = True
    mask = tuple(bool(f) for f in flags & moving)
    return mask if any(mask) else (True,) * n


class FleetCoverage:
    """Each robot's swept strips (its `Coverage`), and the team's union, for the page."""

    def __init__(self, names: Sequence[str], colours: Sequence[str]) -> None:
        self.names = tuple(names)
        self.colours = dict(zip(names, colours, strict=True))
        self.plan: FieldPlan | None = None
        self.field: Polygon | None = None
        self.cover: dict[str, Coverage] = {}
        self._routes: dict[str, tuple[XY | None, ...]] = {n: () for n in names}
        self._masks: dict[str, tuple[bool, ...] | None] = {n: None for n in names}
        self._team: tuple[tuple[int, ...], dict[str, Any]] | None = None

    def set_plan(self, plan: FieldPlan | None, field: Polygon | None) -> None:
        """A new plan (or none): every robot's coverage starts afresh at its width."""
        self.plan, self.field = plan, field
        self.cover = {}
        if plan is not None:
            self.cover = {n: Coverage(plan.width_m, field) for n in self.names}
        self._masks = {n: self._mask(n) for n in self.names}
        self._team = None

    def reset(self, name: str) -> None:
        """The plan was sent to this robot: its coverage starts afresh."""
        if self.plan is not None:
            self.cover[name] = Coverage(self.plan.width_m, self.field)
            self._team = None

    def set_route(self, name: str, route_xy: Sequence[XY | None]) -> None:
        self._routes[name] = tuple(route_xy)
        self._masks[name] = self._mask(name)

    def _mask(self, name: str) -> tuple[bool, ...] | None:
        return None if self.plan is None else working_mask(self._routes[name], self.plan)

    def pose(self, name: str, x: float, y: float, segment: int | None) -> None:
        """A pose of robot `name`; `segment` is the one it drives in auto, or None."""
        c = self.cover.get(name)
        if c is None:
            return
        mask = self._masks[name]
        working = (
            segment is not None and mask is not None and 0 <= segment < len(mask) and mask[segment]
        )
        c.pose(x, y, working)

    def covered_m2(self, name: str) -> float | None:
        c = self.cover.get(name)
        return None if c is None else float(c.covered.area)

    def team(self) -> dict[str, Any]:
        """The union of every robot's strips: area and share of the field."""
        key = tuple(c.version for c in self.cover.values())
        if self._team is not None and self._team[0] == key:
            return self._team[1]
        union: BaseGeometry = cover_union([c.covered for c in self.cover.values()])
        out: dict[str, Any] = {"covered_m2": round(float(union.area), 2), "ratio": None}
        if self.field is not None and self.field.area > 0:
            inside = float(shapely.intersection(union, self.field).area)
            out["ratio"] = round(inside / float(self.field.area), 5)
        self._team = (key, out)
        return out

    def messages(self, full: bool) -> list[dict[str, Any]]:
        """One coverage message per robot: everything (`full`, a new page) or the new strips
        (only robots that swept some)."""
        if self.plan is None:
            if not full:
                return []
            return [
                {
                    "type": "coverage",
                    "robot_id": n,
                    "colour": self.colours[n],
                    "reset": True,
                    "polygons": [],
                    "width_m": None,
                }
                for n in self.names
            ]
        strips = {n: (c.full() if full else c.take_new()) for n, c in self.cover.items()}
        if not full and not any(strips.values()):
            return []
        team = self.team()
        out = []
        for n, c in self.cover.items():
            if not full and not strips[n]:
                continue
            out.append(
                {
                    "type": "coverage",
                    "robot_id": n,
                    "colour": self.colours[n],
                    "reset": full,
                    "polygons": strips[n],
                    "width_m": c.width_m,
                    **c.figures(),
                    "team": team,
                }
            )
        return out


__all__ = [
    "PALETTE",
    "ErrorTally",
    "FleetCoverage",
    "RobotSpec",
    "check_fleet",
    "fleet_abort_reply",
    "parse_robot",
    "resolve_target",
    "robot_colour",
    "robot_row",
    "robots_message",
    "working_mask",
]
