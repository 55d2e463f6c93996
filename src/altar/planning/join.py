"""Joining a line from any pose: a planned, feasible path instead of a large tracking error.

A tracking law steering a large cross-track or heading error through saturated yaw-rate and
wheel limiters is a nonlinear loop: it can settle into a limit cycle (the `default` law of the
last round did, ±0.65 m from 1 m beside the line). Here the large error never reaches the law.
From the vehicle's pose the planner builds a path that ends ON the line and tangent to it:

    [lead-in straight, to slow down] · turn 1 (to an intercept angle) · straight · turn 2 (onto
    the line)

Each turn is clothoid – arc – clothoid (planning/corner.py's shape), with its curvature within
what the wheel pairs and the yaw-rate cap allow at the join speed and its curvature rate within
the yaw acceleration, so the path is drivable and the tracker only ever sees small errors. Among
the intercept angles, both turning senses and a few join speeds, the quickest path that joins
before `max_end_m` and approaches the line from one side (no crossing that would count as
acquisition: no overshoot) wins. Turns are forward only, so there is no reversal and no pivot
(r.3).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from altar.planning.corner import Corner, CornerLimits, curvature_limit, turn_shape

Point = tuple[float, float]

#: Intercept headings tried, relative to the line (deg), both senses: fine near zero so small
#: offsets join gently; beyond 90° the straight runs away from the line first, which is how a
#: hairpin between two close lines fits (a bulb turn: out, then round onto the line).
_INTERCEPTS_DEG: tuple[float, ...] = (1.0, 2.0, 3.5, 5.0, 7.5, 10.0, 14.0, 19.0, 25.0, 32.0)
_INTERCEPTS_DEG += (40.0, 50.0, 60.0, 72.0, 85.0, 100.0, 115.0, 130.0, 145.0, 160.0, 172.0)
_INTERCEPTS_RAD = tuple(sg * math.radians(d) for d in _INTERCEPTS_DEG for sg in (1.0, -1.0))

#: A candidate's rank, lowest first: (late, excursion to the cm, steep last turn) in an
#: order that depends on whether the vehicle has joined already, then its length or time.
_Key = tuple[float, ...]

#: A turn's samples in the line frame: along, lateral, heading, and its length.
_Samples = tuple[list[float], list[float], list[float], float]


def _both_ways(turn: float) -> tuple[float, ...]:
    """A heading change the short way and the long way round (a loop), loops below 355°."""
    other = turn - math.copysign(2.0 * math.pi, turn) if turn != 0.0 else 0.0
    return (turn,) if abs(other) > 1.97 * math.pi or other == turn else (turn, other)


#: Excursions are compared to this resolution (m); within it the quicker path wins.
_EXCURSION_STEP_M = 0.01


@dataclass(frozen=True, slots=True)
class JoinParams:
    """Tunables of the join planner (true units)."""

    #: Join speeds tried, as fractions of the vehicle's top speed × the speed scale; the
    #: quickest join that stays on its side wins.
    speed_fractions: tuple[float, ...] = (0.35, 0.5, 0.65)
    #: Fraction of the curvature the limits allow, kept as tracking headroom.
    curvature_fraction: float = 0.9
    #: No join is planned within these of the line (m, rad): the tracker's linear range.
    on_line_m: float = 0.03
    on_line_rad: float = math.radians(4.0)
    #: Once the path comes this close to the line heading along it, it must stay this close
    #: (m): inside the r.1 band with a margin for tracking.
    band_m: float = 0.03
    #: The path counts as on the line (acquired, as the metrics' 55 mm do) from this close (m):
    #: a start within it facing across has joined already, and every excursion counts.
    acquire_m: float = 0.07
    #: From this far along past joining, the path must be inside the band (m): the metrics
    #: score the row as settled 2 m on, and the executed path needs room to converge.
    settle_m: float = 1.5
    #: A crossing counts as joining (the metrics' acquisition) when the heading is within 90°
    #: of the line's; a planned crossing keeps this clear of that (rad), because the executed
    #: path is never the planned one (an unlearnt skid turns wider and crosses later, flatter).
    crossing_margin_rad: float = math.radians(20.0)
    #: Deceleration planned on the lead-in (m/s²).
    decel_mps2: float = 2.0
    #: Sampling step (m).
    step_m: float = 0.01


@dataclass(frozen=True, slots=True)
class _Candidate:
    length_m: float
    turn1: float
    straight_m: float
    turn2: float


def _turn_samples(turn: float, kappa: float, clothoid: float, heading: float) -> _Samples | None:
    """A turn started at the origin with `heading`, in the line's frame: along and lateral
    offsets and headings of its samples, and its length."""
    if abs(turn) < 1e-9:
        return [0.0], [0.0], [heading], 0.0
    shape = turn_shape(turn, kappa, clothoid, 0.05)
    if shape is None:
        return None
    c, s = math.cos(heading), math.sin(heading)
    us = [c * x - s * y for x, y in zip(shape.xs, shape.ys, strict=True)]
    ws = [s * x + c * y for x, y in zip(shape.xs, shape.ys, strict=True)]
    hs = [heading + (1.0 if turn >= 0 else -1.0) * abs(t) for t in shape.th]
    return us, ws, hs, shape.total


def _excursion(
    us: list[float],
    ws: list[float],
    hs: list[float],
    p: JoinParams,
    joined: bool = False,
) -> float:
    """How far the path leaves the band once it has joined the line (m, 0 = none), as the
    metrics score it: joined at the first sample within `acquire_m` heading along the line
    (or a crossing between two samples: steep paths step over the band); from there every
    excursion to the far side beyond the band is an overshoot, and after `settle_m` of travel
    any excursion beyond the band counts (the settled row; counted in distance travelled, not
    along the line, so a loop after joining is no way round it). `joined`: the vehicle has
    been on the line already (pushed off it, or a corner ran wide), so the clock runs from the
    start."""
    along_cos = -math.sin(p.crossing_margin_rad)
    worst = 0.0
    side = 0.0
    travelled: float | None = 0.0 if joined else None
    prev_u, prev_w = us[0], ws[0]
    for u, w, h in zip(us, ws, hs, strict=True):
        if travelled is None:
            met = abs(w) <= p.acquire_m or prev_w * w < 0.0
            if met and math.cos(h) > along_cos:
                travelled = 0.0
                before = prev_w if abs(prev_w) > p.acquire_m else w
                side = math.copysign(1.0, before) if before != 0.0 else 0.0
        else:
            step = math.hypot(u - prev_u, w - prev_w)
            if travelled < p.settle_m <= travelled + step:
                # The straight between the turns is one step: where it passes settle_m.
                w_at = prev_w + (w - prev_w) * (p.settle_m - travelled) / step
                worst = max(worst, abs(w_at) - p.band_m)
            travelled += step
        if travelled is not None:
            if side != 0.0:
                worst = max(worst, -side * w - p.band_m)
            if travelled >= p.settle_m:
                worst = max(worst, abs(w) - p.band_m)
        prev_u, prev_w = u, w
    return worst


def _search(
    w0: float,
    phi0: float,
    lead_m: float,
    kappa: float,
    clothoid: float,
    max_end_m: float,
    p: JoinParams,
    joined: bool = False,
) -> tuple[_Key, _Candidate] | None:
    """The best joining path (rank key, candidate) in the line frame (start at along 0,
    lateral w0, heading phi0 relative to the line, then lead_m straight), ranked: joins
    before max_end_m, no excursion once joined (`_excursion`), then the least excursion (to
    the centimetre), then shortest. None when no candidate joins at all."""
    n_lead = max(1, math.ceil(lead_m / 0.05))
    lead_w = [w0 + lead_m * math.sin(phi0) * i / n_lead for i in range(n_lead + 1)]
    lead_h = [phi0] * (n_lead + 1)
    lead_u = [lead_m * math.cos(phi0) * i / n_lead for i in range(n_lead + 1)]
    w_l = lead_w[-1]
    u_l = lead_u[-1]
    ranked: list[tuple[_Key, _Candidate]] = []
    shapes: dict[tuple[float, float], _Samples | None] = {}

    def shape(turn: float, heading: float) -> _Samples | None:
        key = (turn, heading)
        if key not in shapes:
            shapes[key] = _turn_samples(turn, kappa, clothoid, heading)
        return shapes[key]

    for phi_i in _INTERCEPTS_RAD:
        sin_i = math.sin(phi_i)
        base1 = math.atan2(math.sin(phi_i - phi0), math.cos(phi_i - phi0))
        for turn1 in _both_ways(base1):
            t1 = shape(turn1, phi0)
            if t1 is None:
                continue
            w1 = w_l + t1[1][-1]
            for turn2 in _both_ways(-phi_i):
                t2 = shape(turn2, phi_i)
                if t2 is None:
                    continue
                # The straight between the turns closes the remaining offset.
                d = -(w1 + t2[1][-1]) / sin_i
                if d < 0.0:
                    continue
                w2 = w1 + d * sin_i
                u2 = u_l + t1[0][-1] + d * math.cos(phi_i)
                us = [*lead_u, *(u_l + u for u in t1[0]), *(u2 + u for u in t2[0])]
                ws = [*lead_w, *(w_l + w for w in t1[1]), *(w2 + w for w in t2[1])]
                hs = [*lead_h, *t1[2], *t2[2]]
                bad = _excursion(us, ws, hs, p, joined)
                end = u2 + t2[0][-1]
                cand = _Candidate(lead_m + t1[3] + d + t2[3], turn1, d, turn2)
                late = 0 if end <= max_end_m else 1
                # Onto the line with more than a quarter turn only where nothing gentler fits
                # (a bulb turn): the last turn is where an unlearnt skid runs wide.
                steep = 1 if abs(turn2) > 0.5 * math.pi else 0
                # Excursions equal to the centimetre tie (a start on the line facing across
                # makes every path cross it alike): then the shortest wins, not the shallowest
                # intercept, which would creep back to the line over metres.
                excursion = (_quantise(bad), steep)
                # Joined already, a late end no longer means a segment never acquired: a
                # small excursion beats a loop that ends in time.
                key = (*excursion, late) if joined else (late, *excursion)
                ranked.append(((*key, cand.length_m), cand))
    if not ranked:
        return None
    return min(ranked, key=lambda rc: rc[0])


def _quantise(excursion_m: float) -> float:
    """An excursion rounded up to the centimetre, so near-equal ones rank by length."""
    return math.ceil(excursion_m / _EXCURSION_STEP_M) * _EXCURSION_STEP_M


def _lead_m(v_mps: float, v_j: float, p: JoinParams) -> float:
    """Straight lead-in that slows a faster vehicle down to the join speed (m)."""
    return max(0.0, (v_mps * v_mps - v_j * v_j) / (2.0 * p.decel_mps2))


def needs_join(lateral_m: float, heading_error_rad: float, p: JoinParams) -> bool:
    """Whether the pose is outside the tracker's linear range of the line."""
    return abs(lateral_m) > p.on_line_m or abs(heading_error_rad) > p.on_line_rad


def plan_join(
    x_m: float,
    y_m: float,
    heading_rad: float,
    v_mps: float,
    line_start: Point,
    line_heading_rad: float,
    max_end_m: float,
    yaw_scale: float,
    speed_scale: float,
    limits: CornerLimits,
    p: JoinParams,
    joined: bool = False,
) -> Corner | None:
    """A drivable path from the pose onto the line (through line_start at line_heading_rad),
    joining it at most max_end_m along it from the pose's projection where possible.
    `joined`: the vehicle has been on this line already (every excursion from here counts).

    Returned as a sampled Corner whose `corner` is the joining point on the line and whose
    `speed_mps` is the join speed. None when the pose is already on the line.
    """
    ch, sh = math.cos(line_heading_rad), math.sin(line_heading_rad)
    rx, ry = x_m - line_start[0], y_m - line_start[1]
    w0 = -sh * rx + ch * ry
    phi0 = math.atan2(
        math.sin(heading_rad - line_heading_rad), math.cos(heading_rad - line_heading_rad)
    )
    if not needs_join(w0, phi0, p):
        return None
    # A few join speeds: slower turns tighter once the wheels' and the yaw rate's limits bind,
    # faster gets there sooner. Each slows down first on a straight lead-in if the vehicle
    # moves faster; moving, turning at once at its own speed is tried too. Among the paths
    # that stay on their side, the quickest wins.
    v_least = 2.0 * limits.min_wheel_speed_mps
    v_top = limits.max_speed_mps * speed_scale
    speeds = [v_top * f for f in p.speed_fractions if v_top * f >= v_least] or [v_least]
    if min(speeds) < v_mps <= v_top:
        speeds.append(v_mps)
    best: tuple[_Key, _Candidate, float, float, float] | None = None
    for v_j in speeds:
        k_lim = curvature_limit(v_j, yaw_scale, speed_scale, limits)
        if not k_lim > 0.25:
            continue
        kappa = k_lim * p.curvature_fraction
        clothoid = max(0.05, v_j * v_j * kappa / (yaw_scale * limits.max_yaw_accel_radps2))
        lead = _lead_m(v_mps, v_j, p)
        found = _search(w0, phi0, lead, kappa, clothoid, max_end_m, p, joined)
        if found is None:
            continue
        key = (*found[0][:-1], found[0][-1] / v_j)
        if best is None or key < best[0]:
            best = (key, found[1], v_j, kappa, clothoid)
    if best is None:
        return None
    _, cand, v_j, kappa, clothoid = best
    lead = _lead_m(v_mps, v_j, p)
    return _sample(
        (x_m, y_m),
        heading_rad,
        lead,
        cand,
        kappa,
        clothoid,
        v_j,
        line_start,
        line_heading_rad,
        p.step_m,
    )


def _sample(
    start: Point,
    heading: float,
    lead_m: float,
    cand: _Candidate,
    kappa: float,
    clothoid: float,
    v_j: float,
    line_start: Point,
    line_heading: float,
    step: float,
) -> Corner:
    """Integrate the curvature profile of lead-in, turn 1, straight, turn 2 at `step`."""
    pieces: list[tuple[str, float, float]] = []  # (kind, length, signed turn)
    if lead_m > 0.0:
        pieces.append(("line", lead_m, 0.0))
    for turn in (cand.turn1, None, cand.turn2):
        if turn is None:
            if cand.straight_m > 0.0:
                pieces.append(("line", cand.straight_m, 0.0))
            continue
        if abs(turn) < 1e-9:
            continue
        shape = turn_shape(turn, kappa, clothoid, step)
        if shape is not None:
            pieces.append(("turn", shape.total, turn))
    x, y, h = start[0], start[1], heading
    xs, ys, hs, ks = [x], [y], [h], [0.0]
    for kind, length, turn in pieces:
        n = max(1, math.ceil(length / step))
        ds = length / n
        if kind == "line":
            for _ in range(n):
                x += math.cos(h) * ds
                y += math.sin(h) * ds
                xs.append(x)
                ys.append(y)
                hs.append(h)
                ks.append(0.0)
            continue
        sign = 1.0 if turn >= 0.0 else -1.0
        a = abs(turn)
        k_peak = kappa if clothoid * kappa < a else a / clothoid
        arc = max(0.0, (a - clothoid * k_peak) / k_peak)

        def k_at(s: float, c: float = clothoid, kp: float = k_peak, ar: float = arc) -> float:
            total = 2.0 * c + ar
            if s < c:
                return kp * s / c
            if s > c + ar:
                return kp * max(0.0, total - s) / c
            return kp

        # Scale so the turn's heading change is exact whatever the discretisation.
        raw = sum(k_at((i + 0.5) * ds) for i in range(n)) * ds
        f = a / raw if raw > 0.0 else 1.0
        for i in range(n):
            km = k_at((i + 0.5) * ds) * f * sign
            hm = h + km * ds * 0.5
            x += math.cos(hm) * ds
            y += math.sin(hm) * ds
            h += km * ds
            xs.append(x)
            ys.append(y)
            hs.append(h)
            ks.append(k_at((i + 1) * ds) * f * sign)
    # CornerPiece assumes equal spacing: report the mean one (the pieces' own steps differ
    # from it only by their rounding to whole samples, well under a millimetre).
    total = 0.0
    for i in range(1, len(xs)):
        total += math.hypot(xs[i] - xs[i - 1], ys[i] - ys[i - 1])
    ds_mean = total / max(1, len(xs) - 1)
    ch, sh = math.cos(line_heading), math.sin(line_heading)
    u_end = ch * (xs[-1] - line_start[0]) + sh * (ys[-1] - line_start[1])
    join_point = (line_start[0] + u_end * ch, line_start[1] + u_end * sh)
    return Corner(
        corner=join_point,
        turn_rad=hs[-1] - heading,
        tangent_m=0.0,
        speed_mps=v_j,
        max_curvature_per_m=kappa,
        clothoid_m=clothoid,
        xs=tuple(xs),
        ys=tuple(ys),
        headings=tuple(hs),
        curvatures=tuple(ks),
        step_m=ds_mean,
    )
