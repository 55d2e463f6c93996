"""Every input of the onboard chain, in order, as it happens: the record `altar replay` feeds.

The runtime is asynchronous and wall-clock driven, so the only faithful record of what the chain
saw is the sequence of calls made on it. `RecordingChain` adopts a built `OnboardChain` (its whole
state, so whatever the chain grows stays carried) and reports each call before running it:
measurements with their arrival times, mode changes, manual speeds (dead-man zeroes included),
aborts, external trips (bumper, battery, link loss), estimator resets, the route as it stands
before each step when it changed, and each step's time. Trips the chain takes inside its own
step are outputs, not inputs, and are not reported as inputs.
"""

from __future__ import annotations

import contextlib
import dataclasses
from collections.abc import Callable
from typing import Any, Protocol

from altar.control.chain import ChainOutput, OnboardChain
from altar.control.failsafe import StopReason
from altar.estimation.measurements import (
    HeadingMeasurement,
    OdometryMeasurement,
    PositionMeasurement,
)
from altar.recorder.codec import plain
from altar.vehicle.params import VehicleParams


class ChainListener(Protocol):
    """Told each call: `payload` holds the call's arguments as they are (frozen dataclasses,
    tuples), so the tap costs the chain nothing; the listener makes them plain when it encodes."""

    def chain_input(self, kind: str, t_s: float | None, payload: dict[str, Any]) -> None: ...

    def chain_output(self, out: ChainOutput) -> None: ...


class RecordingChain(OnboardChain):
    """An `OnboardChain` that tells `listener` about every input and every output."""

    listener: ChainListener

    @classmethod
    def adopt(cls, chain: OnboardChain, listener: ChainListener) -> RecordingChain:
        """Take over `chain`'s state (call before it is used; the caller drops `chain`)."""
        new = cls.__new__(cls)
        new.__dict__.update(chain.__dict__)
        new.listener = listener
        new._in_step = False
        new._route_seen = None
        new._scale_seen = new.speed_scale
        _tap_reset(new, listener)
        return new

    _in_step: bool
    _route_seen: tuple[tuple[tuple[float, float], ...], int] | None
    _scale_seen: float

    def on_position(self, m: PositionMeasurement, t_arrival_s: float) -> None:
        self.listener.chain_input("position", t_arrival_s, {"m": m})
        super().on_position(m, t_arrival_s)

    def on_heading(self, m: HeadingMeasurement, t_arrival_s: float) -> None:
        self.listener.chain_input("heading", t_arrival_s, {"m": m})
        super().on_heading(m, t_arrival_s)

    def on_odometry(self, m: OdometryMeasurement, t_arrival_s: float) -> None:
        self.listener.chain_input("odometry", t_arrival_s, {"m": m})
        super().on_odometry(m, t_arrival_s)

    def set_mode(self, mode: int) -> None:
        self.listener.chain_input("set_mode", None, {"mode": mode})
        super().set_mode(mode)

    def set_manual(self, v_mps: float, omega_radps: float) -> None:
        self.listener.chain_input("set_manual", None, {"v_mps": v_mps, "omega_radps": omega_radps})
        super().set_manual(v_mps, omega_radps)

    def abort(self) -> None:
        self.listener.chain_input("abort", None, {})
        super().abort()

    def trip(self, reason: StopReason, detail: str) -> tuple[StopReason, ...]:
        if not self._in_step:
            self.listener.chain_input("trip", None, {"reason": int(reason), "detail": detail})
        return super().trip(reason, detail)

    def step(self, t_s: float) -> ChainOutput:
        route = (self.route.waypoints, self.route.cursor)
        if route != self._route_seen:
            self.listener.chain_input("route", None, {"waypoints": route[0], "cursor": route[1]})
        if self.speed_scale != self._scale_seen:
            self._scale_seen = self.speed_scale
            self.listener.chain_input("speed_scale", None, {"speed_scale": self.speed_scale})
        self.listener.chain_input("step", t_s, {})
        self._in_step = True
        try:
            out = super().step(t_s)
        finally:
            self._in_step = False
        self._route_seen = (self.route.waypoints, self.route.cursor)
        self.listener.chain_output(out)
        return out


def _tap_reset(chain: RecordingChain, listener: ChainListener) -> None:
    """Report estimator resets (the Controller node resets it when a calibration ends)."""
    est = chain.estimator
    original: Callable[[], None] = est.reset

    def reset() -> None:
        listener.chain_input("reset_estimator", None, {})
        original()

    # An instance attribute shadows the method: the estimator classes stay untouched. A slotted
    # estimator refuses it, and its resets go unrecorded.
    with contextlib.suppress(AttributeError):
        setattr(est, "reset", reset)  # noqa: B010


def chain_description(
    chain: OnboardChain,
    controller: str,
    vehicle: VehicleParams,
    antenna_m: tuple[float, float] = (0.0, 0.0),
) -> dict[str, Any]:
    """What a fresh, identical chain is built from (the recording's `altar.chain` metadata):
    the controller's registry name and the parameters it was built with, the estimator's name
    and parameters, the configured vehicle and antenna, every chain and route parameter."""
    est = chain.estimator
    est_params = getattr(est, "params", None)
    ctrl_params = getattr(chain.controller, "params", None)
    return {
        "controller": controller,
        "controller_class": type(chain.controller).__name__,
        "controller_params": plain(ctrl_params) if dataclasses.is_dataclass(ctrl_params) else None,
        "estimator": est.name,
        "estimator_params": plain(est_params) if dataclasses.is_dataclass(est_params) else None,
        "antenna_m": list(antenna_m),
        "chain_params": plain(chain.params),
        "route_params": plain(chain.route.params),
        "vehicle": plain(vehicle),
    }
