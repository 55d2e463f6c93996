"""A team in the simulator: one world with N vehicles, N onboard chains and the supervisor core,
in one process (docs/fleet.md).

Each vehicle's dynamics and sensors are the single-robot world's (altar.sim.world.World, its own
seed); what is shared is the ground: the bodies are checked against each other at every 10 ms
step, so contacts (body overlaps) and the smallest centre-to-centre distance are counted in the
world, from the true poses. Each robot runs the same OnboardChain as `altar sim`, fed the same
way (altar.sim.run.feed_measurements). The supervisor sees what the robots report (their
estimates and whether they are stopped for good) and answers with waypoints appended to their
routes, as it would over the ALTAR protocol.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace

from altar.control.chain import MODE_AUTO, ChainOutput, ChainParams, OnboardChain
from altar.control.failsafe import StopReason
from altar.control.limits import LimiterParams
from altar.estimation.select import estimator_factory, estimator_for_controller
from altar.fleet.supervisor import RobotState, Supervisor
from altar.fleetwork.scenario import FleetScenario
from altar.guidance.registry import make_controller
from altar.planning.route import Route, RouteParams
from altar.planning.segments import effective_radius_m
from altar.sim.run import CONTROL_EVERY_STEPS, feed_measurements
from altar.sim.scenario import StartPose
from altar.sim.trajectory import Trajectory
from altar.sim.world import World
from altar.vehicle.params import ROBUROC4, VehicleParams

#: The supervisor's rate over the 100 Hz dynamics (10 Hz).
SUPERVISOR_EVERY_STEPS = 10
#: After the field is done, the run ends once every vehicle has stood this long (s).
STANDSTILL_END_S = 0.5


@dataclass(slots=True)
class RobotRun:
    name: str
    trajectory: Trajectory = field(default_factory=Trajectory)
    stop_reason: StopReason | None = None
    down_at_s: float | None = None


@dataclass(slots=True)
class FleetResult:
    scenario: FleetScenario
    supervisor: Supervisor
    runs: list[RobotRun]
    #: When the last robot finished its work (None: the field was not finished).
    time_s: float | None
    min_separation_m: float
    contacts: int
    duration_limited: bool


def _corners(
    x: float, y: float, h: float, half_l: float, half_w: float
) -> list[tuple[float, float]]:
    c, s = math.cos(h), math.sin(h)
    return [
        (x + c * a - s * b, y + s * a + c * b)
        for a, b in ((half_l, half_w), (-half_l, half_w), (-half_l, -half_w), (half_l, -half_w))
    ]


def bodies_overlap(
    a: tuple[float, float, float], b: tuple[float, float, float], params: VehicleParams
) -> bool:
    """Whether two vehicle rectangles (x, y, heading) overlap (separating axis test)."""
    hl, hw = params.length_m / 2.0, params.width_m / 2.0
    pa, pb = _corners(*a, hl, hw), _corners(*b, hl, hw)
    for h in (a[2], a[2] + math.pi / 2.0, b[2], b[2] + math.pi / 2.0):
        ux, uy = math.cos(h), math.sin(h)
        ra = [ux * x + uy * y for x, y in pa]
        rb = [ux * x + uy * y for x, y in pb]
        if max(ra) < min(rb) or max(rb) < min(ra):
            return False
    return True


def simulate_fleet(
    fs: FleetScenario,
    params: VehicleParams = ROBUROC4,
    progress: Callable[[float, Supervisor], None] | None = None,
) -> FleetResult:
    """Run a fleet scenario until every robot that is up has finished its work and stands, or
    the scenario's duration limit."""
    sc = fs.base
    run = sc.field_run
    assert run is not None, "a fleet scenario has a [field]"
    names = [m.name for m in fs.members]
    given = [(m.start.x_m, m.start.y_m) if m.start is not None else None for m in fs.members]
    sup = Supervisor(run.plan, names, params, fs.params, given, sc.speed_scale)
    worlds: list[World] = []
    chains: list[OnboardChain] = []
    factors: list[float] = []
    for k, m in enumerate(fs.members):
        start = m.start or StartPose(*sup.default_start(k), math.degrees(sup.default_heading(k)))
        rsc = fs.scenario_for(k, start)
        robot_params = replace(params, wheel_factor=rsc.configured_wheel_factor)
        make_est = estimator_factory(
            rsc.robot.estimator or estimator_for_controller(rsc.controller),
            rsc.configured_antenna_m,
        )
        worlds.append(World(rsc, params))
        chains.append(
            OnboardChain(
                make_controller(rsc.controller, robot_params),
                make_est(robot_params),
                Route(RouteParams(turn_radius_m=effective_radius_m(robot_params))),
                ChainParams(
                    limiter=LimiterParams.for_vehicle(robot_params),
                    speed_scale=sc.speed_scale,
                ),
            )
        )
        factors.append(robot_params.wheel_factor)
    runs = [RobotRun(n) for n in names]
    n = len(names)
    outs: list[ChainOutput | None] = [None] * n
    stops = [f for f in fs.faults if f.device == "robot"]
    silences = [f for f in fs.faults if f.device != "robot"]
    index = {nm: k for k, nm in enumerate(names)}
    diag = math.hypot(params.length_m, params.width_m)
    min_sep = math.inf
    contacts = 0
    touching: set[tuple[int, int]] = set()
    finished_at: float | None = None
    still_since: float | None = None
    limit = sc.duration_limit_s
    step_no = 0
    segs = [0] * n
    modes = [0] * n
    while True:
        t = worlds[0].t
        poses = [(w.state.x_m, w.state.y_m, w.state.heading_rad) for w in worlds]
        speeds = [w.true_speeds() for w in worlds]
        if step_no % CONTROL_EVERY_STEPS == 0:
            for f in stops:
                k = index[f.robot]
                if f.active(t) and chains[k].safety_stop is None:
                    chains[k].trip(
                        StopReason.SAFETY_STOP, f"fault: {f.robot} stops at {f.at_s:g} s"
                    )
            for k in range(n):
                w, ch = worlds[k], chains[k]
                for f in silences:
                    if index[f.robot] == k and f.active(t):
                        # Nothing arrives from the silent device.
                        if f.device == "gps":
                            w.pop_gps()
                        else:
                            w.pop_compass()
                feed_measurements(w, ch, factors[k])
                out = ch.step(w.robot_time(t))
                w.set_robot_command(out.v_mps, out.omega_radps, factors[k])
                segs[k], modes[k] = out.segment_index, out.mode
                outs[k] = out
                if ch.safety_stop is not None and runs[k].down_at_s is None:
                    runs[k].down_at_s = t
                    runs[k].stop_reason = ch.safety_stop
        if step_no % SUPERVISOR_EVERY_STEPS == 0:
            states = {}
            for k, nm in enumerate(names):
                # What the robot reports: its estimate (the true pose before its first cycle).
                last = outs[k]
                est = last.estimate if last is not None else None
                ok = est is not None and math.isfinite(est.x_m)
                x, y = (est.x_m, est.y_m) if est is not None and ok else poses[k][:2]
                states[nm] = RobotState(x, y, speeds[k][0], chains[k].safety_stop is not None)
            for cmd in sup.step(t, states):
                ch = chains[index[cmd.robot]]
                if cmd.abort:
                    ch.abort()
                    continue
                for x, y in cmd.append:
                    ch.route.add(x, y)
                if cmd.auto and ch.mode != MODE_AUTO and ch.safety_stop is None:
                    ch.set_mode(MODE_AUTO)
            # The core counts a robot down as finished with its work: with every robot down the
            # field is not done (it then runs to the duration limit, exit 3).
            up = any(not r.down for r in sup.robots.values())
            if finished_at is None and sup.finished and up:
                finished_at = t
            if progress is not None and step_no % 6000 == 0:
                progress(t, sup)
        for k in range(n):
            x, y, h = poses[k]
            v, w_ = speeds[k]
            st = worlds[k].state
            runs[k].trajectory.append(
                t, x, y, h, v, w_, st.v_left_mps, st.v_right_mps, segs[k], modes[k]
            )
        for i in range(n):
            xi, yi, _ = poses[i]
            for j in range(i + 1, n):
                d = math.hypot(xi - poses[j][0], yi - poses[j][1])
                if d < min_sep:
                    min_sep = d
                if d < diag:
                    pair = (i, j)
                    if bodies_overlap(poses[i], poses[j], params):
                        if pair not in touching:
                            touching.add(pair)
                            contacts += 1
                    else:
                        touching.discard(pair)
        if finished_at is not None:
            if all(abs(s[0]) < 0.01 for s in speeds):
                if still_since is None:
                    still_since = t
                elif t - still_since >= STANDSTILL_END_S - 1e-9:
                    break
            else:
                still_since = None
        if t >= limit - 1e-9:
            break
        if all(r.down for r in sup.robots.values()) and all(abs(s[0]) < 0.01 for s in speeds):
            break  # every robot down and standing: nothing more will happen
        for w in worlds:
            w.step()
        step_no += 1
    done = finished_at is not None
    return FleetResult(
        fs,
        sup,
        runs,
        finished_at,
        min_sep if n > 1 else math.inf,
        contacts,
        not done,
    )


__all__ = ["FleetResult", "RobotRun", "bodies_overlap", "simulate_fleet"]
