"""`altar replay`: the recorded inputs fed, in order, into a fresh onboard chain.

The recording's `/chain/input` channel holds every call made on the chain (measurements with
their arrival times, mode changes, manual speeds, trips, estimator resets, the route, each
step's time). Replay builds a new chain from the recorded configuration (`altar.chain`
metadata) and makes the same calls; nothing else in the file is read, so a file stripped of
its commands and estimator channels replays the same. Each step's (v, ω) is then compared, bit
for bit, with the recorded commands (or another recording's, `reference`).

With another controller or configuration, replay is an OPEN-LOOP what-if: the measurements are
still those the recorded law's motion produced, so the new law's commands never moved anything.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from altar.control.chain import ChainOutput, ChainParams, OnboardChain
from altar.control.failsafe import StopReason
from altar.estimation.estimator import Estimator
from altar.estimation.fusion import FusionEstimator, FusionParams
from altar.estimation.measurements import (
    HeadingMeasurement,
    OdometryMeasurement,
    PositionMeasurement,
)
from altar.estimation.passthrough import PassthroughEstimator
from altar.guidance.base import Controller
from altar.guidance.registry import make_controller
from altar.planning.route import Route, RouteParams
from altar.recorder import schemas as ch
from altar.recorder.codec import bits, build, from_bits, plain, to_float
from altar.recorder.reader import LogError, RunLog
from altar.vehicle.params import VehicleParams


@dataclass(frozen=True, slots=True)
class ChainSetup:
    """What a chain is built from (decoded `altar.chain` metadata)."""

    controller: str
    estimator: str
    estimator_params: dict[str, Any] | None
    chain_params: ChainParams
    route_params: RouteParams
    vehicle: VehicleParams
    #: The parameters the controller was built with (None: from the vehicle, as the registry
    #: builds them).
    controller_params: dict[str, Any] | None = None
    antenna_m: tuple[float, float] = (0.0, 0.0)


@dataclass(frozen=True, slots=True)
class ReplayReport:
    cycles: int
    identical: int
    max_diff_v_mps: float
    max_diff_omega_radps: float
    #: Robot time of the first differing cycle, None when all are identical.
    first_difference_t_s: float | None
    #: Replayed with another controller or configuration: an open-loop what-if.
    what_if: bool

    def as_json(self) -> dict[str, Any]:
        return {
            "cycles": self.cycles,
            "identical": self.identical,
            "max_diff_v_mps": self.max_diff_v_mps,
            "max_diff_omega_radps": self.max_diff_omega_radps,
        }


def recorded_setup(log: RunLog) -> ChainSetup:
    desc = log.meta("altar.chain")
    if not desc:
        raise LogError(f"{log.paths[0]}: no altar.chain metadata: not a recording of the chain")
    return ChainSetup(
        controller=str(desc["controller"]),
        estimator=str(desc["estimator"]),
        estimator_params=desc.get("estimator_params"),
        chain_params=build(ChainParams, desc["chain_params"]),
        route_params=build(RouteParams, desc["route_params"]),
        vehicle=build(VehicleParams, desc["vehicle"]),
        controller_params=desc.get("controller_params"),
        antenna_m=tuple(to_float(a) for a in desc.get("antenna_m", (0.0, 0.0))),  # type: ignore[arg-type]
    )


def make_controller_for(setup: ChainSetup) -> Controller:
    """The recorded law with the parameters it ran with (each law takes one params object)."""
    ctrl = make_controller(setup.controller, setup.vehicle)
    params = getattr(ctrl, "params", None)
    if setup.controller_params is None or not dataclasses.is_dataclass(params):
        return ctrl
    try:
        return type(ctrl)(build(type(params), setup.controller_params))  # type: ignore[call-arg]
    except (TypeError, ValueError, KeyError):
        return ctrl


def make_estimator(setup: ChainSetup) -> Estimator:
    if setup.estimator == "fusion":
        params = (
            build(FusionParams, setup.estimator_params)
            if setup.estimator_params is not None
            else FusionParams(half_track_m=setup.vehicle.half_track_m)
        )
        return FusionEstimator(params)
    if setup.estimator == "passthrough":
        return PassthroughEstimator(setup.vehicle.half_track_m, setup.antenna_m)
    raise LogError(f"recorded estimator {setup.estimator!r} is not one replay can build")


def build_chain(setup: ChainSetup) -> OnboardChain:
    return OnboardChain(
        make_controller_for(setup),
        make_estimator(setup),
        Route(setup.route_params),
        setup.chain_params,
    )


def chain_inputs(log: RunLog) -> list[dict[str, Any]]:
    """Every recorded chain call, in order (the file holds them in one message per step)."""
    batches = sorted(log.topic(ch.CHAIN_INPUT.topic), key=lambda r: int(r["seq"]))
    return [entry for batch in batches for entry in batch["inputs"]]


def run_inputs(chain: OnboardChain, inputs: Iterable[dict[str, Any]]) -> list[ChainOutput]:
    """Make the recorded calls on `chain`; return each step's output."""
    outputs: list[ChainOutput] = []
    for r in inputs:
        kind = r["kind"]
        t = to_float(r["t"]) if r.get("t") is not None else math.nan
        if kind == "position":
            chain.on_position(build(PositionMeasurement, r["m"]), t)
        elif kind == "heading":
            chain.on_heading(build(HeadingMeasurement, r["m"]), t)
        elif kind == "odometry":
            chain.on_odometry(build(OdometryMeasurement, r["m"]), t)
        elif kind == "step":
            outputs.append(chain.step(t))
        elif kind == "set_mode":
            chain.set_mode(int(r["mode"]))
        elif kind == "set_manual":
            chain.set_manual(to_float(r["v_mps"]), to_float(r["omega_radps"]))
        elif kind == "abort":
            chain.abort()
        elif kind == "trip":
            chain.trip(StopReason(int(r["reason"])), str(r["detail"]))
        elif kind == "reset_estimator":
            chain.estimator.reset()
        elif kind == "speed_scale":
            chain.speed_scale = to_float(r["speed_scale"])
        elif kind == "route":
            route = chain.route
            route.clear()
            for x, y in r["waypoints"]:
                route.add(to_float(x), to_float(y))
            route.select(int(r["cursor"]))
        # Any other kind is context written by a newer recorder, not a call this chain knows.
    return outputs


def recorded_commands(log: RunLog) -> list[tuple[float, float]]:
    return [
        (from_bits(c["v_bits"]), from_bits(c["omega_bits"])) for c in log.topic(ch.COMMAND.topic)
    ]


def compare(
    outputs: list[ChainOutput], reference: list[tuple[float, float]], what_if: bool
) -> ReplayReport:
    identical = 0
    dv = dw = 0.0
    first: float | None = None
    for i, out in enumerate(outputs):
        if i >= len(reference):
            first = out.t_s if first is None else first
            continue
        v, w = reference[i]
        same = bits(out.v_mps) == bits(v) and bits(out.omega_radps) == bits(w)
        identical += same
        if not same and first is None:
            first = out.t_s
        dv = max(dv, abs(out.v_mps - v))
        dw = max(dw, abs(out.omega_radps - w))
    if len(reference) > len(outputs) and first is None:
        first = math.inf
    return ReplayReport(len(outputs), identical, dv, dw, first, what_if)


def replay(
    log: RunLog,
    *,
    reference: RunLog | None = None,
    controller: str | None = None,
    setup: ChainSetup | None = None,
) -> ReplayReport:
    """Replay `log`; compare with `reference`'s commands (default: its own)."""
    recorded = recorded_setup(log)
    chosen = setup if setup is not None else recorded
    if controller is not None:
        make_controller(controller)  # ValueError on an unknown name
        chosen = replace(chosen, controller=controller, controller_params=None)
    what_if = chosen != recorded
    inputs = chain_inputs(log)
    if not inputs:
        raise LogError(f"{log.paths[0]}: no {ch.CHAIN_INPUT.topic} messages to replay")
    commands = recorded_commands(reference if reference is not None else log)
    if not commands:
        raise LogError(
            f"{(reference or log).paths[0]}: no {ch.COMMAND.topic} messages to compare with "
            "(give --reference ORIGINAL.mcap)"
        )
    outputs = run_inputs(build_chain(chosen), inputs)
    if log.truncated and reference is None:
        # A run cut short (SIGKILL) may end between a step's inputs and its command.
        outputs = outputs[: len(commands)]
    return compare(outputs, commands, what_if)


def setup_from_robot_config(path: Path, recorded: ChainSetup) -> ChainSetup:
    """A what-if setup from a robot.toml, built as the robot's Runtime builds its chain."""
    from altar.estimation.select import estimator_for_controller
    from altar.geo import LocalFrame
    from altar.runtime.config import ConfigError, load_robot_config

    try:
        rt = load_robot_config(path).runtime
    except ConfigError as e:
        raise LogError(str(e)) from None
    failsafe = rt.failsafe
    if rt.planner.geofence and rt.planner.origin is not None:
        frame = LocalFrame.at(*rt.planner.origin)
        fence = tuple(frame.to_local(*p) for p in rt.planner.geofence)
        holes = tuple(tuple(frame.to_local(*p) for p in h) for h in rt.planner.geofence_holes)
        failsafe = replace(failsafe, geofence_local=fence, geofence_holes_local=holes)
    estimator = estimator_for_controller(rt.controller)
    params = (
        plain(FusionParams(antenna_m=rt.antenna_m, half_track_m=rt.vehicle.half_track_m))
        if estimator == "fusion"
        else None
    )
    return ChainSetup(
        controller=rt.controller,
        estimator=estimator,
        estimator_params=params,
        chain_params=ChainParams(
            failsafe=failsafe,
            speed_scale=rt.speed_scale,
            control_period_s=rt.control.control_period_s,
        ),
        route_params=recorded.route_params,
        vehicle=rt.vehicle,
        antenna_m=rt.antenna_m,
    )
