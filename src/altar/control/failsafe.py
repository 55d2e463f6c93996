"""Failsafes judged on the estimator's health (so a bridged gap does not stop the robot)."""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum


class StopReason(IntEnum):
    """Why the chain stopped the vehicle: the protocol's system error codes."""

    BATTERY_LOW = 0x01
    STUCK = 0x02
    GPS_LOST = 0x03
    RTK_LOST = 0x04
    HEADING_LOST = 0x05
    VEHICLE_LINK_LOST = 0x06


@dataclass(frozen=True, slots=True)
class FailsafeParams:
    """Limits (s) on the estimate's health in auto."""

    #: No usable position for longer than this → stop (the estimator's bridge limit).
    position_bridge_s: float = 2.0
    #: Heading rejected or silent for longer than this → stop.
    heading_timeout_s: float = 0.5

    def __post_init__(self) -> None:
        if not (self.position_bridge_s > 0 and self.heading_timeout_s > 0):
            raise ValueError("FailsafeParams: limits must be > 0 s")


def check_estimate(
    position_age_s: float, heading_age_s: float, p: FailsafeParams
) -> StopReason | None:
    """The first failsafe the estimate's health trips, or None (ages in s)."""
    if position_age_s > p.position_bridge_s:
        return StopReason.GPS_LOST
    if heading_age_s > p.heading_timeout_s:
        return StopReason.HEADING_LOST
    return None
