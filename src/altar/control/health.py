"""What the chain reports about its own view of the robot: status 0x15 Diagnostics' content.

Built each control cycle from the estimate and the chain's GPS clock tracker; the protocol
server, the dashboard and the hardware launcher only display it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from altar.estimation.monitor import Suspect

__all__ = ["ChainHealth", "Suspect"]


@dataclass(frozen=True, slots=True)
class ChainHealth:
    """The chain's self-assessment (SI units; NaN = not known yet)."""

    #: Latency of the last accepted fix as the chain estimates it (s).
    gps_latency_s: float = math.nan
    #: Robot clock minus GPS time, wrapped to ±43200 s; NaN until settled.
    clock_offset_s: float = math.nan
    #: The lever arm in use (configured, or learnt once learnt) (m).
    antenna_x_m: float = 0.0
    antenna_y_m: float = 0.0
    #: Learnt scales: true ÷ odometry yaw rate (1 − skid) and speed.
    yaw_rate_scale: float = 1.0
    speed_scale: float = 1.0
    clock_settled: bool = False
    lever_arm_learnt: bool = False
    suspect: Suspect = Suspect.NONE

    @property
    def configuration_suspect(self) -> bool:
        return self.suspect is not Suspect.NONE
