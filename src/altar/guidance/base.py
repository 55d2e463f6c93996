"""The controller interface: `step(t, estimate, route) -> Command`, plus `reset()`."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

from altar.estimation.measurements import Estimate
from altar.planning.route import Segment


@dataclass(frozen=True, slots=True)
class RouteView:
    """What a controller may see of the route: the active segment and the one after it."""

    segment: Segment | None
    next_segment: Segment | None = None
    #: Fraction of the maximum linear and angular speed allowed in auto (0, 1].
    speed_scale: float = 1.0


@dataclass(frozen=True, slots=True)
class Diagnostics:
    """For plots and the Guidance status: aim point (m), signed cross-track error, distance."""

    cross_track_m: float = 0.0
    distance_to_target_m: float = 0.0
    heading_error_rad: float = 0.0
    aim_x_m: float | None = None
    aim_y_m: float | None = None


NO_DIAGNOSTICS = Diagnostics()


@dataclass(frozen=True, slots=True)
class Command:
    """A controller's output before the limiters (true m/s, rad/s CCW)."""

    v_mps: float
    omega_radps: float
    diagnostics: Diagnostics = NO_DIAGNOSTICS
    #: Move the planner to the next segment (the controller planned its own turn-in).
    advance: bool = False
    #: The last waypoint is reached: stop and end the route.
    finished: bool = False


STOP = Command(0.0, 0.0)


class Controller(Protocol):
    """A guidance law. Time is given (integral terms need it); no clock is read."""

    name: str

    def reset(self) -> None: ...

    def step(self, t_s: float, estimate: Estimate, route: RouteView) -> Command: ...
