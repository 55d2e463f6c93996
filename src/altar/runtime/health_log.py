"""What the hardware launcher logs of the chain's health: once settled, then on change.

The chain (control/health.py ChainHealth) knows the robot clock's offset from GPS time; the
operator cares about the *system* clock (the one `date` shows, NTP or not), so the launcher gives
it here as system time − robot time at the moment of the report. Pure: every call is given it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from altar.control.health import ChainHealth, Suspect
from altar.estimation.clock import wrap_day
from altar.protocol.codes import suspect_meaning


@dataclass(frozen=True, slots=True)
class HealthLogParams:
    """How much a figure must move to be logged again."""

    clock_s: float = 0.02
    latency_s: float = 0.005
    lever_arm_m: float = 0.01
    scale: float = 0.005


@dataclass(frozen=True, slots=True)
class HealthLine:
    """One line to log: a warning for a suspect configuration, information otherwise."""

    warning: bool
    text: str


def system_minus_gps_s(health: ChainHealth, system_minus_robot_s: float) -> float:
    """System clock − GPS time (s, wrapped to ±12 h); NaN until the chain's offset settles.

    robot − GPS is the chain's offset, so system − GPS = (system − robot) + (robot − GPS).
    """
    if not health.clock_settled or math.isnan(health.clock_offset_s):
        return math.nan
    return wrap_day(system_minus_robot_s + health.clock_offset_s)


class HealthLog:
    """Feed it the latest health now and then; it answers what is worth a log line."""

    def __init__(self, params: HealthLogParams | None = None) -> None:
        self.params = params if params is not None else HealthLogParams()
        self._clock: float | None = None
        self._latency: float | None = None
        self._lever: tuple[float, float, bool] | None = None
        self._scales: tuple[float, float] | None = None
        self._suspect = Suspect.NONE

    def update(self, health: ChainHealth, system_minus_robot_s: float) -> list[HealthLine]:
        p = self.params
        out: list[HealthLine] = []
        if health.suspect is not self._suspect:
            if health.suspect is Suspect.NONE:
                out.append(HealthLine(False, "configuration no longer suspect"))
            else:
                out.append(
                    HealthLine(
                        True,
                        f"configuration suspect: {suspect_meaning(int(health.suspect))} "
                        "(system error 0x0A; check robot.toml)",
                    )
                )
            self._suspect = health.suspect
        if not health.clock_settled:
            return out
        off = system_minus_gps_s(health, system_minus_robot_s)
        if not math.isnan(off) and (self._clock is None or abs(off - self._clock) > p.clock_s):
            out.append(HealthLine(False, f"system clock is {off:+.3f} s off GPS time"))
            self._clock = off
        lat = health.gps_latency_s
        if math.isfinite(lat) and (self._latency is None or abs(lat - self._latency) > p.latency_s):
            out.append(HealthLine(False, f"GPS latency {lat * 1000.0:.0f} ms"))
            self._latency = lat
        lever = (health.antenna_x_m, health.antenna_y_m, health.lever_arm_learnt)
        old = self._lever
        if (
            old is None
            or old[2] != lever[2]
            or math.hypot(lever[0] - old[0], lever[1] - old[1]) > p.lever_arm_m
        ):
            how = "learnt" if health.lever_arm_learnt else "configured"
            out.append(
                HealthLine(
                    False,
                    f"antenna lever arm ({how}): x {lever[0]:+.3f} m forward, "
                    f"y {lever[1]:+.3f} m left",
                )
            )
            self._lever = lever
        scales = (health.yaw_rate_scale, health.speed_scale)
        if (
            self._scales is None
            or max(abs(a - b) for a, b in zip(scales, self._scales, strict=True)) > p.scale
        ):
            out.append(
                HealthLine(
                    False,
                    f"learnt scales: yaw rate {scales[0]:.3f}, speed {scales[1]:.3f}",
                )
            )
            self._scales = scales
        return out
