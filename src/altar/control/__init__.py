"""Control: the P controllers of 5.2 and the velocity limiters of 5.3."""

from altar.control.limits import (
    LimiterParams,
    angular_velocity_limit,
    limit_command,
    linear_velocity_limit,
)
from altar.control.p_control import HelmsmanGains, angle_controller, distance_controller

__all__ = [
    "HelmsmanGains",
    "LimiterParams",
    "angle_controller",
    "angular_velocity_limit",
    "distance_controller",
    "limit_command",
    "linear_velocity_limit",
]
