"""Coverage planning of one field polygon (local metres): headland passes, rows, turns, a route.

The construction, after Fields2Cover's stages (headlands → swaths at the best angle → route order
→ turns), with this project's vehicle and corner planner:
1. Headland passes are rings inside the boundary: pass k's centre line is the boundary offset
   inwards by d0 + k·W, where d0 = max(W/2, the body's half width + the tracking margin) puts
   the implement's edge on the boundary; route corners where the body would sweep past the
   boundary are moved in (clearance.py). Holes (obstacles) get their rings too.
2. The area inside the headlands (the boundary offset by d0 + (N-1)·W + W/2) is cut by parallel
   lines W apart at the row angle; concave fields and holes split a line into several rows.
   Rows are grouped into cells: consecutive lines with the same number of overlapping pieces
   (rows.py).
3. In each cell the rows are visited in the pattern's order (order.py); every row's waypoints lie
   `overrun` beyond the worked area (turns.py) so the vehicle is still on the row, working, when
   its implement crosses the headland's inner edge. A turn is the row's end, a headland leg and
   the next row's start: the leg is square to the rows where it fits in the headland, else it
   joins the two row ends directly.
4. After the rows, the headland passes, each ring closed and run on a little past its start so
   its seam is covered, entered where the transit turns gently (headland.py). Cells are joined by
   transits that step square off and onto rows (space.py).
Every turn and transit is checked to keep the body's reach inside the boundary and off the holes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from shapely.geometry import Polygon

from altar.field.clearance import keep_corners_in
from altar.field.headland import run_headlands
from altar.field.order import parse_pattern, pattern_name, row_order
from altar.field.rows import MIN_ROW_M, Row, auto_angle, cells, count_rows, math_dir, rows_rotated
from altar.field.space import (
    HEADLAND,
    ROW,
    TRANSIT,
    TURN,
    WORKING_KINDS,
    XY,
    RouteBuilder,
    TransitSpace,
    cell_transit,
    turn_inside,
)
from altar.field.turns import (
    TRACKING_MARGIN_M,
    TurnNeeds,
    corner_room_m,
    corner_sweeps,
    turn_needs,
)
from altar.planning.route import RouteParams
from altar.planning.segments import change_segment_distance
from altar.vehicle.params import VehicleParams

MAX_HEADLAND_PASSES = 12


class PlanError(ValueError):
    """A field that cannot be planned as asked: the message says why and what to change."""


@dataclass(frozen=True, slots=True)
class PlanRequest:
    width_m: float
    #: None = the fewest passes whose turns fit inside the boundary.
    headland_passes: int | None = None
    #: Row direction, degrees clockwise from true north in [0, 180); None = auto (fewest turns).
    angle_deg: float | None = None
    pattern: str = "auto"
    start_xy: XY | None = None
    max_waypoints: int = RouteParams().capacity
    max_waypoint_distance_m: float = math.inf

    def __post_init__(self) -> None:
        if not (math.isfinite(self.width_m) and self.width_m > 0.0):
            raise PlanError(f"width {self.width_m!r} m must be a positive number")
        if self.headland_passes is not None and not self.headland_passes >= 0:
            raise PlanError(f"headland passes {self.headland_passes!r} must be ≥ 0")
        if self.angle_deg is not None and not math.isfinite(self.angle_deg):
            raise PlanError(f"angle {self.angle_deg!r} is not a number")
        try:
            parse_pattern(self.pattern)
        except ValueError as e:
            raise PlanError(str(e)) from None


@dataclass(frozen=True, slots=True)
class FieldPlan:
    """A planned route over a field, in the field's local frame (m)."""

    waypoints: tuple[XY, ...]
    #: One kind per segment (waypoint i → i+1): row, turn, headland, transit.
    kinds: tuple[str, ...]
    rows: tuple[tuple[XY, XY], ...]
    headlands: tuple[tuple[XY, ...], ...]
    field: Polygon
    inner: Polygon
    width_m: float
    headland_passes: int
    angle_deg: float
    pattern: str
    #: Turns whose leg is shorter than the corner planner needs (cells too narrow for the pattern).
    tight_turns: int

    @property
    def field_m2(self) -> float:
        return float(self.field.area)

    @property
    def distance_m(self) -> float:
        w = self.waypoints
        return sum(math.dist(w[i], w[i + 1]) for i in range(len(w) - 1))

    def is_working(self, segment: int) -> bool:
        return 0 <= segment < len(self.kinds) and self.kinds[segment] in WORKING_KINDS


def _plan_with(
    field: Polygon, req: PlanRequest, vehicle: VehicleParams, needs: TurnNeeds, passes: int
) -> tuple[FieldPlan | None, str]:
    w = req.width_m
    d0 = first_pass_m(w, needs)
    depth = d0 + (passes - 1) * w + w / 2.0 if passes > 0 else d0 - w / 2.0
    inner = field.buffer(-depth, quad_segs=4) if depth > 0 else field
    if inner.is_empty or inner.area < w * MIN_ROW_M:
        return None, (
            f"the field is too small for one row at width {w:g} m inside {passes} headland "
            f"pass(es) ({field.area:.0f} m²)"
        )
    inner_poly = (
        inner
        if isinstance(inner, Polygon)
        else max(getattr(inner, "geoms", [inner]), key=lambda g: g.area)
    )
    angle = auto_angle(inner_poly, w) if req.angle_deg is None else req.angle_deg % 180.0
    phi = math_dir(angle)
    pieces: list[list[Row]] = []
    for g in getattr(inner, "geoms", [inner]):
        if isinstance(g, Polygon) and not g.is_empty:
            by_line, _ = rows_rotated(g, phi, w)
            pieces += cells(by_line)
    if not pieces:
        return None, f"no row of at least {MIN_ROW_M:g} m fits at width {w:g} m"

    kind, k = parse_pattern(req.pattern)
    if kind == "auto":
        k = max(1, math.ceil(needs.min_leg_m / w - 1e-9))
        kind = "boustrophedon" if k == 1 else "skip"
    elif k * w < needs.min_leg_m - 1e-9:
        k_fit = math.ceil(needs.min_leg_m / w - 1e-9)
        return None, (
            f"pattern {req.pattern} turns {k * w:g} m across, but the corner planner needs "
            f"{needs.min_leg_m:g} m for this vehicle (r.3: no spin turns); use --pattern "
            f"{pattern_name('skip', k_fit)} or a wider implement"
        )
    # Transits keep the body inside with r.1's tracking error allowed for, as the first pass does.
    space = TransitSpace(field, needs.body_reach_m, needs.body_half_width_m + TRACKING_MARGIN_M)
    c, s = math.cos(phi), math.sin(phi)

    def world(x: float, y: float) -> XY:
        return (c * x - s * y, s * x + c * y)

    e = needs.overrun_m
    b = RouteBuilder()
    tight = 0
    problems: list[str] = []
    remaining = list(range(len(pieces)))
    here: XY = req.start_xy if req.start_xy is not None else (0.0, 0.0)
    first = True
    while remaining:
        # Next cell: the one whose possible first row start is nearest.
        best: tuple[float, int, bool, bool] | None = None
        for ci in remaining:
            cell = pieces[ci]
            order = row_order(len(cell), kind, k) or list(range(len(cell)))
            for rev in (False, True):
                r = cell[order[0] if not rev else order[-1]]
                for plus in (True, False):
                    sx = r.ex0 - e if plus else r.ex1 + e
                    d = math.dist(here, world(sx, r.y))
                    if best is None or d < best[0]:
                        best = (d, ci, rev, plus)
        assert best is not None
        _, ci, rev, plus = best
        remaining.remove(ci)
        cell = pieces[ci]
        maybe = row_order(len(cell), kind, k)
        if maybe is None:
            maybe = list(range(len(cell)))
        order = maybe[::-1] if rev else maybe
        prev: Row | None = None
        fwd = plus  # direction of the current row: True = towards the rows' +x end
        for ri in order:
            r = cell[ri]
            if prev is None:
                start = world(r.ex0 - e, r.y) if fwd else world(r.ex1 + e, r.y)
                if first:
                    b.start(start)
                    first = False
                else:
                    into = world(1.0, 0.0) if fwd else world(-1.0, 0.0)
                    for p in cell_transit(space, b, start, into, needs):
                        if not space.clear(b.here, p):
                            problems.append("transit")
                        b.to(p, TRANSIT)
            else:
                # Turn at the end the previous row finished on.
                if fwd:
                    xe = max(prev.ex1, r.ex1) + e
                    direct = [world(prev.ex1 + e, prev.y), world(r.ex1 + e, r.y)]
                else:
                    xe = min(prev.ex0, r.ex0) - e
                    direct = [world(prev.ex0 - e, prev.y), world(r.ex0 - e, r.y)]
                square = [world(xe, prev.y), world(xe, r.y)]
                legs = square
                if not turn_inside(space, square):
                    # An oblique edge: the two row ends differ along the rows. The straight leg
                    # between them meets one row at an acute angle, which the vehicle cuts, so
                    # that row's end (or the next row's start) goes unworked; a step square to
                    # the rows at that end keeps its corner at 90°.
                    ends = (prev.ex1 + e, r.ex1 + e) if fwd else (prev.ex0 - e, r.ex0 - e)
                    step = stepped_turn(ends, prev.y, r.y, fwd, needs.min_leg_m)
                    stepped = [world(x, y) for x, y in step]
                    legs = stepped if len(stepped) == 3 and turn_inside(space, stepped) else direct
                if abs(r.y - prev.y) < needs.min_leg_m - 1e-6:
                    # Rows closer than the corner planner's least leg (a cell too narrow for
                    # the pattern's stride): a square turn has no drivable corner and the law
                    # loops there, which near the boundary swings the body out of the field.
                    # Where the headland is too shallow for it (beside a hole), the omega starts
                    # up to OMEGA_PULL_BACK_M before the row ends: a metre of two rows unworked
                    # rather than a loop into the hole.
                    x_end = xe - e if fwd else xe + e
                    for back in OMEGA_PULL_BACK_M:
                        at = x_end - back if fwd else x_end + back
                        omega = [world(x, y) for x, y in omega_turn(at, prev.y, r.y, fwd, needs)]
                        if turn_inside(space, omega):
                            legs = omega
                            break
                    else:
                        tight += 1
                if not turn_inside(space, legs):
                    problems.append("turn")
                b.to(legs[0], ROW)
                for p in legs[1:]:
                    b.to(p, TURN)
                fwd = not fwd
            prev = r
        assert prev is not None
        b.to(world(prev.ex1 + e, prev.y) if fwd else world(prev.ex0 - e, prev.y), ROW)
        here = b.here

    seam = e + w
    rings = run_headlands(field, d0, w, passes, seam, b, space, needs, problems)
    if problems:
        n_turn = problems.count("turn")
        n_transit = problems.count("transit")
        return None, (
            f"{n_turn} turn(s) and {n_transit} transit(s) would take the body outside the "
            f"boundary with {passes} headland pass(es)"
        )
    points, kinds = keep_corners_in(
        b.points, b.kinds, field, corner_sweeps(vehicle), needs, vehicle.length_m / 2.0
    )
    rows_out: list[tuple[XY, XY]] = []
    for cell in pieces:
        for r in cell:
            rows_out.append((world(r.x0, r.y), world(r.x1, r.y)))
    plan = FieldPlan(
        waypoints=tuple(points),
        kinds=tuple(kinds),
        rows=tuple(rows_out),
        headlands=tuple(rings),
        field=field,
        inner=inner_poly,
        width_m=w,
        headland_passes=passes,
        angle_deg=angle,
        pattern=pattern_name(kind, k),
        tight_turns=tight,
    )
    return plan, ""


def stepped_turn(
    ends: tuple[float, float], y0: float, y1: float, fwd: bool, step_m: float
) -> list[XY]:
    """A headland turn between row ends (in the rows' frame: rows along x at y0 then y1; the
    first row runs +x when `fwd`) whose corners are none sharper than 90°.

    The straight leg from end to end makes an acute angle with the row that reaches further
    out; a step of `step_m` square to the rows at that end turns it into a 90° corner, and the
    corner between step and leg is obtuse while the step is no longer than the rows' spacing.
    Both legs are at least `step_m` long (the corner planner's room), else the straight leg is
    returned: ends that nearly line up make a corner near 90° anyway."""
    x0, x1 = ends
    direct = [(x0, y0), (x1, y1)]
    if abs(y1 - y0) < step_m:
        return direct
    side = 1.0 if y1 > y0 else -1.0
    beyond = (x0 - x1) if fwd else (x1 - x0)  # > 0: the first row reaches further out
    rest = math.hypot(x1 - x0, abs(y1 - y0) - step_m)  # the leg after the step
    if rest < step_m:
        return direct
    if beyond > 0.0:
        return [(x0, y0), (x0, y0 + side * step_m), (x1, y1)]
    return [(x0, y0), (x1, y1 - side * step_m), (x1, y1)]


def first_pass_m(width_m: float, needs: TurnNeeds) -> float:
    """Distance of the first headland pass from the boundary: the implement's edge on it, but no
    nearer than the body's half width and the tracking margin."""
    return max(width_m / 2.0, needs.body_half_width_m + TRACKING_MARGIN_M)


#: The omega turn's first and last legs leave the rows at this angle (degrees): about the least
#: depth into the headland for a RobuROC4 (20°: 3.0 m beyond the row ends, 1.1 m to the side).
OMEGA_ANGLE_DEG = 20.0
#: How far before the rows' ends an omega turn may start where the headland is shallow (m).
OMEGA_PULL_BACK_M = (0.0, 0.5, 1.0, 1.5, 2.0)


def omega_turn(x_end: float, y0: float, y1: float, fwd: bool, needs: TurnNeeds) -> list[XY]:
    """A turn between rows too close for a square one (in the rows' frame: rows along x at y0
    then y1, worked up to x = x_end; the first row runs +x when `fwd`): out of the row turning
    away from the next one by OMEGA_ANGLE_DEG, across both rows' ends, and back in the same way.
    Every leg is long enough for the corner planner at its corners (turns of 90° + the angle at
    the middle, of the angle at the rows), so r.3 holds without a loop. The gentle corner at the
    row needs only its own change distance past the worked area, not a square corner's."""
    a = math.radians(OMEGA_ANGLE_DEG)
    rp = RouteParams()
    overrun = (
        change_segment_distance(math.pi - a, 1e9, rp.turn_radius_m, rp.min_change_distance_m) + 0.05
    )
    out = 1.0 if fwd else -1.0
    xe = x_end + out * overrun
    room = corner_room_m(needs, math.pi / 2.0 + a)
    leg = 2.0 * room
    side = 1.0 if y1 > y0 else -1.0
    q = max(leg * math.sin(a), (leg - abs(y1 - y0)) / 2.0)  # the middle leg is long enough too
    p = q / math.tan(a)
    return [(xe, y0), (xe + out * p, y0 - side * q), (xe + out * p, y1 + side * q), (xe, y1)]


def min_headland_passes(req: PlanRequest, needs: TurnNeeds) -> int:
    """Fewest passes whose headland is deep enough for a square turn (overrun + body reach)."""
    w = req.width_m
    d0 = first_pass_m(w, needs)
    depth_needed = needs.overrun_m + needs.body_reach_m
    return max(1, math.ceil((depth_needed - d0 - w / 2.0) / w - 1e-9) + 1)


def plan_field(field: Polygon, req: PlanRequest, vehicle: VehicleParams) -> FieldPlan:
    """Plan a field polygon (local metres, holes = obstacles). Raises PlanError with the reason."""
    needs = turn_needs(vehicle)
    if req.headland_passes is not None:
        tries = [req.headland_passes]
    else:
        n0 = min_headland_passes(req, needs)
        if n0 > MAX_HEADLAND_PASSES:  # a very narrow width: no pass count would be tried
            raise PlanError(
                f"width {req.width_m:g} m: the turns need {n0} headland passes, more than the "
                f"{MAX_HEADLAND_PASSES} planned at most; give a wider width or --headland-passes"
            )
        tries = list(range(n0, min(n0 + 4, MAX_HEADLAND_PASSES) + 1))
    reason = ""
    for n in tries:
        plan, reason = _plan_with(field, req, vehicle, needs, n)
        if plan is not None:
            _check_limits(plan, req)
            return plan
        if "too small" in reason or "pattern" in reason:
            break
    hint = ""
    if "outside" in reason:
        hint = (
            f"; try --headland-passes {min_headland_passes(req, needs)} or more"
            if req.headland_passes is not None
            else f" (tried {tries[0]}..{tries[-1]} passes); try another --angle or --pattern"
        )
    raise PlanError(reason + hint)


def _check_limits(plan: FieldPlan, req: PlanRequest) -> None:
    n = len(plan.waypoints)
    if n > req.max_waypoints:
        raise PlanError(
            f"the route has {n} waypoints, more than the robot's {req.max_waypoints} "
            "(waypoint list capacity); split the field or use a wider implement"
        )
    far = max(math.hypot(x, y) for x, y in plan.waypoints)
    if far > req.max_waypoint_distance_m:
        raise PlanError(
            f"a waypoint lies {far:.0f} m from the mission origin, beyond the robot's "
            f"max_waypoint_distance_m {req.max_waypoint_distance_m:.0f} m; raise "
            "[mission] max_waypoint_distance_m in robot.toml (or --max-distance here)"
        )


__all__ = [
    "HEADLAND",
    "ROW",
    "TRANSIT",
    "TURN",
    "WORKING_KINDS",
    "FieldPlan",
    "PlanError",
    "PlanRequest",
    "auto_angle",
    "count_rows",
    "plan_field",
]
