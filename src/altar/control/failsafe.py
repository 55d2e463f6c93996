"""Failsafes judged on the estimator's health, so a gap it bridges does not stop the robot.

The policy (runtime issue, shared by `altar sim` and the robot), in auto:
- no usable position for longer than the bridge limit → stop, 0x03;
- heading rejected or silent for longer than its limit → stop, 0x05;
- position mode below RTK fixed (when RTK fixed is required) → stop, 0x04 — or, with
  `rtk_loss = "slow"`, cap auto at 25 %, stay in auto and only report 0x04;
and in every mode: no vehicle feedback for longer than its limit → zero command, 0x06.
A stop is followed by 0x08, leaves the robot in mode 2 and never resumes by itself.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum


class StopReason(IntEnum):
    """System error codes of the protocol (a failsafe's cause, or the stop itself)."""

    BATTERY_LOW = 0x01
    STUCK = 0x02
    GPS_LOST = 0x03
    RTK_LOST = 0x04
    HEADING_LOST = 0x05
    VEHICLE_LINK_LOST = 0x06
    SAFETY_STOP = 0x08
    #: Not a stop: the runtime restarted from kept state (it stands in mode 2 until commanded).
    RUNTIME_RESTARTED = 0x09
    #: Not a stop: the chain's innovations stay out of range (Diagnostics `suspect` says which).
    CONFIG_SUSPECT = 0x0A
    #: v1.1: no RTCM frame forwarded to the receiver for the configured timeout.
    RTK_CORRECTIONS_LOST = 0x0C


RTK_LOSS_ACTIONS = ("stop", "slow")


@dataclass(frozen=True, slots=True)
class FailsafeParams:
    """Limits (s) on the estimate's health and what RTK loss does."""

    #: No usable position for longer than this → stop (the estimator's bridge limit).
    position_bridge_s: float = 2.0
    #: Heading rejected or silent for longer than this → stop.
    heading_timeout_s: float = 0.5
    #: Auto needs RTK fixed (refused otherwise) and losing it trips the RTK failsafe.
    require_rtk_fixed: bool = True
    #: "stop" (0x04, 0x08, mode 2) or "slow" (cap at slow_speed_scale, stay in auto, 0x04).
    rtk_loss: str = "stop"
    slow_speed_scale: float = 0.25
    #: No odometry from the vehicle base for longer than this → zero command, 0x06.
    vehicle_feedback_timeout_s: float = 0.5
    #: Stuck: commanded at least this fast (m/s) for stuck_time_s while the estimate says
    #: slower than stuck_speed_mps → stop, 0x02.
    stuck_command_mps: float = 0.3
    stuck_speed_mps: float = 0.05
    stuck_time_s: float = 3.0
    #: In auto, a cross-track error above this after the segment was acquired → stop, 0x08
    #: (None: off, as in `altar sim`, which measures the laws rather than guarding them).
    max_xte_abort_m: float | None = None
    #: Geofence in the local frame (m); leaving it → stop within the cycle, 0x08. Empty: none.
    geofence_local: tuple[tuple[float, float], ...] = ()
    #: Keep-out rings inside the geofence (a field's holes, m): entering one stops like leaving.
    geofence_holes_local: tuple[tuple[tuple[float, float], ...], ...] = ()

    def __post_init__(self) -> None:
        for name in ("position_bridge_s", "heading_timeout_s", "vehicle_feedback_timeout_s"):
            if not getattr(self, name) > 0:
                raise ValueError(
                    f"FailsafeParams.{name} must be > 0 s, got {getattr(self, name)!r}"
                )
        if self.rtk_loss not in RTK_LOSS_ACTIONS:
            raise ValueError(f"FailsafeParams.rtk_loss {self.rtk_loss!r} is not 'stop' or 'slow'")
        if self.max_xte_abort_m is not None and not self.max_xte_abort_m > 0:
            raise ValueError(f"FailsafeParams.max_xte_abort_m {self.max_xte_abort_m!r} must be > 0")
        if self.geofence_local and len(self.geofence_local) < 3:
            raise ValueError("FailsafeParams.geofence_local needs at least 3 vertices")
        if self.geofence_holes_local and not self.geofence_local:
            raise ValueError("FailsafeParams.geofence_holes_local needs a geofence_local")
        if any(len(h) < 3 for h in self.geofence_holes_local):
            raise ValueError("FailsafeParams.geofence_holes_local: each ring needs 3 vertices")
        if not 0.0 < self.slow_speed_scale <= 1.0:
            raise ValueError(
                f"FailsafeParams.slow_speed_scale {self.slow_speed_scale!r} is not in (0, 1]"
            )


def check_estimate(
    position_age_s: float, heading_age_s: float, p: FailsafeParams
) -> StopReason | None:
    """The first position/heading failsafe the estimate's health trips, or None (ages in s)."""
    if position_age_s > p.position_bridge_s:
        return StopReason.GPS_LOST
    if heading_age_s > p.heading_timeout_s:
        return StopReason.HEADING_LOST
    return None
