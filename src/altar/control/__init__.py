"""Control: the velocity limiters of 5.3 and the onboard chain (5.2's P controllers: guidance)."""

from altar.control.limits import (
    LimiterParams,
    angular_velocity_limit,
    limit_command,
    linear_velocity_limit,
)

__all__ = [
    "LimiterParams",
    "angular_velocity_limit",
    "limit_command",
    "linear_velocity_limit",
]
