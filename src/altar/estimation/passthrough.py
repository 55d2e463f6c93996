"""The worksheets' estimator: the latest measurements passed straight through.

Position is the antenna's (6.4 never compensated the lever arm), heading the compass's, speeds
from the base's odometry. Ages are counted from the arrival of each measurement. It learns
nothing: the learnt fields keep their defaults and the configured antenna.
"""

from __future__ import annotations

import math

from altar.estimation.measurements import (
    MODE_NO_FIX,
    Estimate,
    HeadingMeasurement,
    OdometryMeasurement,
    PositionMeasurement,
)
from altar.vehicle.params import ROBUROC4


class PassthroughEstimator:
    """Latest GPS position, latest compass heading, latest odometry speeds."""

    name = "passthrough"

    def __init__(
        self,
        half_track_m: float = ROBUROC4.half_track_m,
        antenna_m: tuple[float, float] = (0.0, 0.0),
    ) -> None:
        self._half_track_m = half_track_m
        self._antenna_m = antenna_m
        self.reset()

    def reset(self) -> None:
        self._pos: PositionMeasurement | None = None
        self._pos_arrival = -math.inf
        self._heading: HeadingMeasurement | None = None
        self._heading_arrival = -math.inf
        self._v = 0.0
        self._omega = 0.0

    def on_position(self, m: PositionMeasurement, t_arrival_s: float) -> None:
        self._pos = m
        self._pos_arrival = t_arrival_s

    def on_heading(self, m: HeadingMeasurement, t_arrival_s: float) -> None:
        self._heading = m
        self._heading_arrival = t_arrival_s

    def on_odometry(self, m: OdometryMeasurement, t_arrival_s: float) -> None:
        self._v = (m.v_left_mps + m.v_right_mps) / 2.0
        self._omega = (m.v_right_mps - m.v_left_mps) / (2.0 * self._half_track_m)

    def estimate(self, t_s: float) -> Estimate:
        p, h = self._pos, self._heading
        return Estimate(
            t_s,
            p.x_m if p else 0.0,
            p.y_m if p else 0.0,
            h.heading_rad if h else 0.0,
            self._v,
            self._omega,
            t_s - self._pos_arrival,
            t_s - self._heading_arrival,
            p.position_mode if p else MODE_NO_FIX,
            p.satellites if p else 0,
            antenna_m=self._antenna_m,
        )
