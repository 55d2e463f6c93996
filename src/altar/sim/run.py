"""The in-process simulation: the world and the onboard chain in one loop, measurements as values.

Dynamics run at 100 Hz; the chain at 20 Hz (every fifth step), fed whatever measurements have
arrived since the last cycle.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Protocol

from altar.control.chain import MODE_AUTO, ChainOutput, ChainParams, OnboardChain
from altar.control.failsafe import StopReason
from altar.control.limits import LimiterParams
from altar.estimation.estimator import Estimator
from altar.estimation.measurements import (
    HeadingMeasurement,
    OdometryMeasurement,
    PositionMeasurement,
)
from altar.geo import compass_deg_to_heading_rad
from altar.guidance.registry import make_controller
from altar.planning.route import Route, RouteParams
from altar.planning.segments import effective_radius_m
from altar.sim.faults import Faults
from altar.sim.scenario import Scenario
from altar.sim.trajectory import Trajectory
from altar.sim.world import DYNAMICS_DT_S, World
from altar.vehicle.params import ROBUROC4, VehicleParams

CONTROL_EVERY_STEPS = 5  # 20 Hz chain over 100 Hz dynamics
STANDSTILL_SPEED_MPS = 0.01
STANDSTILL_END_S = 0.5


@dataclass(frozen=True, slots=True)
class AimSample:
    t_s: float
    aim_x_m: float | None
    aim_y_m: float | None
    cross_track_m: float
    distance_to_target_m: float
    segment: int


@dataclass(slots=True)
class SimResult:
    scenario: Scenario
    controller: str
    trajectory: Trajectory
    aims: list[AimSample] = field(default_factory=list)
    route_finished_s: float | None = None
    stop_reason: StopReason | None = None


EstimatorFactory = Callable[[VehicleParams], Estimator]


class RunRecorder(Protocol):
    """The flight recorder's hooks (altar.recorder.sim.SimRecorder): it may wrap the chain."""

    def adopt(
        self, chain: OnboardChain, controller: str, params: VehicleParams
    ) -> OnboardChain: ...

    def on_truth(self, t_s: float, *row: float) -> None:
        """One true trajectory row (trajectory.COLUMNS, from x on), each dynamics step."""


def simulate(
    scenario: Scenario,
    controller: str | None = None,
    speed_scale: float | None = None,
    params: VehicleParams = ROBUROC4,
    estimator_factory: EstimatorFactory | None = None,
    record_aims: bool = True,
    estimator: str | None = None,
    recorder: RunRecorder | None = None,
) -> SimResult:
    """Run a scenario to the end of its route (plus 0.5 s standstill) or its duration limit.

    The world is built from the scenario's truth; the onboard chain only from its `[robot]`
    configuration (antenna, wheel factor, estimator; absent = the true value) and `params`, and
    it runs on the robot's clock (offset and stepped as the scenario says), never the true time.
    The estimator: `estimator_factory` if given, else the one named by `estimator` ("fusion",
    "passthrough"), else `[robot].estimator`, else the controller's own (estimation/select.py).
    `[faults]`: only the measurement-level ones (silences, the base's feedback lost) have a
    meaning here; any other raises FaultError (a ValueError) naming it.
    """
    faults = scenario.faults.measurement_level()
    name = controller or scenario.controller
    robot_params = replace(params, wheel_factor=scenario.configured_wheel_factor)
    if estimator_factory is None:
        from altar.estimation.select import estimator_factory as named_factory
        from altar.estimation.select import estimator_for_controller

        estimator_factory = named_factory(
            estimator or scenario.robot.estimator or estimator_for_controller(name),
            scenario.configured_antenna_m,
        )
    world = World(scenario, params)
    route = Route(RouteParams(turn_radius_m=effective_radius_m(robot_params)))
    for x, y in scenario.waypoints:
        route.add(x, y)
    if scenario.start_segment:
        route.select(scenario.start_segment)
    chain = OnboardChain(
        make_controller(name, robot_params),
        estimator_factory(robot_params),
        route,
        ChainParams(
            limiter=LimiterParams.for_vehicle(robot_params),
            speed_scale=speed_scale if speed_scale is not None else scenario.speed_scale,
        ),
    )
    if recorder is not None:
        chain = recorder.adopt(chain, name, robot_params)
    chain.set_mode(MODE_AUTO)
    result = SimResult(scenario, name, Trajectory())
    tr = result.trajectory
    wheel_factor = robot_params.wheel_factor  # the robot's configuration, not the truth
    limit = scenario.duration_limit_s
    segment, mode = 0, MODE_AUTO
    ended = False
    still_since: float | None = None
    step_no = 0
    while True:
        st = world.state
        t = world.t
        v, omega = world.true_speeds()
        if step_no % CONTROL_EVERY_STEPS == 0 and not ended:
            out = _control_cycle(world, chain, world.robot_time(t), wheel_factor, faults)
            world.set_robot_command(out.v_mps, out.omega_radps, wheel_factor)
            segment, mode = out.segment_index, out.mode
            if record_aims:
                d = out.diagnostics
                result.aims.append(
                    AimSample(
                        t,
                        d.aim_x_m,
                        d.aim_y_m,
                        d.cross_track_m,
                        d.distance_to_target_m,
                        out.segment_index,
                    )
                )
            if out.route_finished:
                result.route_finished_s = t
                ended = True
            elif out.stop_reason is not None:
                result.stop_reason = out.stop_reason
                ended = True
        tr.append(
            t,
            st.x_m,
            st.y_m,
            st.heading_rad,
            v,
            omega,
            st.v_left_mps,
            st.v_right_mps,
            segment,
            mode,
        )
        if recorder is not None:
            recorder.on_truth(
                t,
                st.x_m,
                st.y_m,
                st.heading_rad,
                v,
                omega,
                st.v_left_mps,
                st.v_right_mps,
                segment,
                mode,
            )
        if ended:
            if abs(v) < STANDSTILL_SPEED_MPS:
                if still_since is None:
                    still_since = t
                elif t - still_since >= STANDSTILL_END_S - 1e-9:
                    break
            else:
                still_since = None
        if t >= limit - 1e-9:
            break
        world.step()
        step_no += 1
    return result


def feed_measurements(
    world: World,
    chain: OnboardChain,
    wheel_factor: float,
    *,
    odometry: bool = True,
    faults: Faults | None = None,
) -> None:
    """Hand the chain what has arrived since the last cycle: fixes, compass readings, odometry
    (converted with the robot's configured wheel factor). Arrivals are stamped by the robot's
    clock; a fix carries its GPS time (the sentence's UTC), which the chain places itself.
    `faults` (measurement level, on the robot clock): what arrives during a GPS or compass
    silence, and the odometry while the base's feedback is lost, never reaches the chain."""
    clock = world.robot_time
    f = faults if faults is not None else Faults()
    for fix in world.pop_gps():
        if f.active("gps", "silence", clock(fix.t_arrival_s)):
            continue
        chain.on_position(
            PositionMeasurement(
                fix.t_fix_s,
                fix.x_m,
                fix.y_m,
                fix.speed_mps,
                compass_deg_to_heading_rad(fix.course_deg),
                fix.position_mode,
                fix.satellites,
            ),
            clock(fix.t_arrival_s),
        )
    for r in world.pop_compass():
        t_r = clock(r.t_s)
        if f.active("compass", "silence", t_r):
            continue
        chain.on_heading(HeadingMeasurement(t_r, compass_deg_to_heading_rad(r.heading_deg)), t_r)
    if odometry:
        odo = world.odometry()
        t_o = clock(odo.t_s)
        if f.active("base", "loss", t_o):
            return
        chain.on_odometry(
            OdometryMeasurement(
                t_o, odo.v_left_base_mps * wheel_factor, odo.v_right_base_mps * wheel_factor
            ),
            t_o,
        )


def _control_cycle(
    world: World, chain: OnboardChain, t: float, wheel_factor: float, faults: Faults
) -> ChainOutput:
    feed_measurements(world, chain, wheel_factor, faults=faults)
    return chain.step(t)


__all__ = ["DYNAMICS_DT_S", "AimSample", "SimResult", "feed_measurements", "simulate"]
