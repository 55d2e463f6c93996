"""The estimator interface the onboard chain feeds and reads."""

from __future__ import annotations

from typing import Protocol

from altar.estimation.measurements import (
    Estimate,
    HeadingMeasurement,
    OdometryMeasurement,
    PositionMeasurement,
)


class Estimator(Protocol):
    """Measurements in (each with its arrival time on the robot's clock), an estimate out."""

    name: str

    def reset(self) -> None: ...

    def on_position(self, m: PositionMeasurement, t_arrival_s: float) -> None:
        """m.t_s is the fix's time on the robot's clock, placed by the chain's ClockTracker with
        the gps_latency_s this estimator's estimate reports at that moment."""

    def on_heading(self, m: HeadingMeasurement, t_arrival_s: float) -> None: ...

    def on_odometry(self, m: OdometryMeasurement, t_arrival_s: float) -> None: ...

    def estimate(self, t_s: float) -> Estimate: ...
