"""Each failsafe's reaction time and stopping distance at full speed, measured in simulation.

A straight 300 m line driven by the `default` law at full speed; at t = 12 s (cruising at
2.59 m/s) the fault starts. Reaction time: from the fault to the first zero command; stopping
distance: from where the vehicle was when the fault started to where it stands still.
Timer-driven runtime failsafes (link loss, bumper, battery) trip the chain as the runtime does.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from altar.control.chain import MODE_AUTO, ChainParams, OnboardChain
from altar.control.failsafe import FailsafeParams, StopReason
from altar.estimation.select import estimator_for_controller, make_estimator
from altar.guidance.registry import make_controller
from altar.planning.route import Route
from altar.sim.run import feed_measurements
from altar.sim.scenario import Scenario, parse_scenario
from altar.sim.world import World
from altar.vehicle.params import ROBUROC4

FAULT_AT_S = 12.0
CONTROL_EVERY = 5
LINK_TIMEOUT_S = 5.0


@dataclass(frozen=True, slots=True)
class FailsafeFigure:
    name: str
    reaction_s: float | None
    stop_distance_m: float | None
    speed_at_fault_mps: float
    codes: tuple[int, ...]


def _scenario(**sensors: object) -> Scenario:
    data: dict[str, object] = {
        "name": "failsafe-line",
        "origin": {"lat": 57.0147, "lon": 9.986},
        "waypoints": [[0.0, 0.0], [300.0, 0.0]],
        "controller": "default",
        "duration_limit_s": 60.0,
    }
    if sensors:
        data["sensors"] = sensors
    return parse_scenario(data)


FAULTS: dict[str, str] = {
    "gps": "GPS silent (no usable position) → 0x03",
    "heading": "compass silent → 0x05",
    "rtk": "RTK fixed lost (float) → 0x04",
    "vehicle": "vehicle base feedback lost → 0x06",
    "geofence": "leaves the geofence → 0x08",
    "link": "controlling MCC silent (link loss, hold) → 0x08",
    "bumper": "bumper pressed → 0x08",
    "battery": "battery low with hold → 0x01",
    "abort": "MCC Abort",
}


def measure(fault: str) -> FailsafeFigure:
    """Run the line with one fault starting at FAULT_AT_S."""
    far = [FAULT_AT_S, 1000.0]
    sensors: dict[str, object] = {}
    if fault == "gps":
        sensors["gps_outages"] = [far]
    elif fault == "heading":
        sensors["mag_outages"] = [far]
    elif fault == "rtk":
        sensors["rtk_float"] = [far]
    sc = _scenario(**sensors)
    world = World(sc)
    route = Route()
    for x, y in sc.waypoints:
        route.add(x, y)
    failsafe = FailsafeParams()
    fence_x: list[float] = []
    chain = OnboardChain(
        make_controller(sc.controller),
        make_estimator(estimator_for_controller(sc.controller), ROBUROC4),
        route,
        ChainParams(failsafe=failsafe),
    )
    chain.set_mode(MODE_AUTO)
    k = ROBUROC4.wheel_factor
    x_fault = v_fault = 0.0
    reaction: float | None = None
    codes: list[int] = []
    still_since: float | None = None
    step = 0
    while world.t < sc.duration_limit_s:
        t = world.t
        faulty = t >= FAULT_AT_S - 1e-9
        if faulty and not fence_x and fault in ("geofence",):
            fence_x.append(world.state.x_m)
            fence = ((-10.0, -10.0), (fence_x[0], -10.0), (fence_x[0], 10.0), (-10.0, 10.0))
            chain.params = replace(chain.params, failsafe=replace(failsafe, geofence_local=fence))
        if step % CONTROL_EVERY == 0:
            if faulty and x_fault == 0.0:
                x_fault, v_fault = world.state.x_m, world.true_speeds()[0]
            feed_measurements(world, chain, k, odometry=not (faulty and fault == "vehicle"))
            tripped: tuple[StopReason, ...] = ()
            if faulty and chain.safety_stop is None and reaction is None:
                late = t - FAULT_AT_S
                if (
                    fault in ("bumper", "abort")
                    or (fault == "battery" and late >= 2.0 - 1e-9)  # battery statuses: 2 s
                    or (fault == "link" and late >= LINK_TIMEOUT_S - 1e-9)
                ):
                    if fault == "abort":
                        chain.abort()
                    else:
                        reason = (
                            StopReason.BATTERY_LOW
                            if fault == "battery"
                            else (StopReason.SAFETY_STOP)
                        )
                        tripped = chain.trip(reason, fault)
            out = chain.step(t)
            codes += [int(c) for c in (*tripped, *out.alerts)]
            world.set_command(out.v_mps, out.omega_radps)
            if faulty and reaction is None and out.v_mps == 0.0:
                reaction = t - FAULT_AT_S
        if reaction is not None:
            if abs(world.true_speeds()[0]) < 0.01:
                still_since = t if still_since is None else still_since
                if t - still_since > 0.5:
                    break
            else:
                still_since = None
        world.step()
        step += 1
    distance = world.state.x_m - x_fault if reaction is not None else None
    return FailsafeFigure(fault, reaction, distance, v_fault, tuple(codes))


def braking_distance_m(v_mps: float) -> float:
    """Pure braking at the 2.73 m/s² deceleration of table 4.2."""
    return v_mps * v_mps / (2.0 * ROBUROC4.wheel_decel_mps2)


__all__ = ["FAULTS", "FailsafeFigure", "braking_distance_m", "measure"]
