"""ChainHealth (control/health.py) as status 0x15 Diagnostics (protocol.md, version 1.1)."""

from __future__ import annotations

import math

from altar.control.health import ChainHealth
from altar.protocol import DiagnosticsFlag, DiagnosticsStatus


def diagnostics_status(
    health: ChainHealth,
    *,
    recording: bool = False,
    corrections_flowing: bool = False,
    correction_age_s: float = math.nan,
) -> DiagnosticsStatus:
    """The wire form of the chain's health, with what the runtime adds: `recording` while the
    flight recorder writes its file (bit1), the RTCM forwarder's state (bit2 and the correction
    age; NaN when none is configured, as the contract says)."""
    flags = 0
    if health.configuration_suspect:
        flags |= DiagnosticsFlag.CONFIGURATION_SUSPECT
    if recording:
        flags |= DiagnosticsFlag.RECORDING
    if corrections_flowing:
        flags |= DiagnosticsFlag.CORRECTIONS_FLOWING
    if health.clock_settled:
        flags |= DiagnosticsFlag.CLOCK_SETTLED
    if health.lever_arm_learnt:
        flags |= DiagnosticsFlag.LEVER_ARM_LEARNT
    return DiagnosticsStatus(
        health.gps_latency_s,
        health.clock_offset_s if health.clock_settled else math.nan,
        correction_age_s,
        health.antenna_x_m,
        health.antenna_y_m,
        health.yaw_rate_scale,
        health.speed_scale,
        int(flags),
        int(health.suspect),
    )
