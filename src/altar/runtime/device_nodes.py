"""The device nodes of table 6.1: GPS, Magnetometer and RobuROC4, drivers in, topics out.

Each node only translates: a driver's parsed sentences or statuses become topic messages (SI units,
robot time), and the RobuROC4 node sends the ROC4SetVelocity topic to the base.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from typing import Protocol

from altar.drivers.robubox import (
    BaseEvent,
    BatterySample,
    DifferentialSample,
    FeedbackLost,
    FeedbackRestored,
    IoCardSample,
    LocalizationSample,
)
from altar.drivers.serial_port import Received
from altar.estimation.calibration import CompassCalibration
from altar.estimation.magnetometer import WORKSHEET_IRON, heading_mag_deg, to_internal_rad
from altar.nmea import Ohpr, PashrPos
from altar.runtime.topics import (
    GpsPosition,
    Heading,
    Roc4Battery,
    Roc4IoCard,
    Roc4Position,
    Roc4Velocity,
    Topics,
)

log = logging.getLogger(__name__)

SECONDS_PER_DAY = 86400.0
NO_FIX = 255


class SentenceSource(Protocol):
    def add_listener(self, listener: Callable[[Received], None]) -> None: ...


class BaseDriver(Protocol):
    def add_listener(self, listener: Callable[[BaseEvent], None]) -> None: ...

    def set_command(self, v_mps: float, omega_radps: float) -> tuple[float, float]: ...


class GpsNode:
    """MB100 `$PASHR,POS` → GPSPosition: the arrival on the robot clock and the fix's GPS time.

    The system clock is never consulted: on a robot without NTP it can be seconds or hours off
    GPS time. The sentence's UTC time of day goes out as it is, and the chain (its clock tracker)
    learns how robot time and GPS time relate from the arrivals. A fix without a UTC time cannot
    be placed in time and is dropped (counted in `without_time`).
    """

    def __init__(self, topics: Topics, driver: SentenceSource) -> None:
        self.topics = topics
        self.fixes = 0
        self.without_position = 0
        self.without_time = 0
        driver.add_listener(self._on_sentence)

    def _on_sentence(self, r: Received) -> None:
        s = r.sentence
        if not isinstance(s, PashrPos):
            return
        if s.lat_deg is None or s.lon_deg is None:
            self.without_position += 1
            return
        if s.utc_s is None:
            if not self.without_time:
                log.warning("GPS: a fix without UTC time was dropped (cannot be placed in time)")
            self.without_time += 1
            return
        mode = s.mode if s.mode in (0, 1, 2, 3) else NO_FIX
        self.fixes += 1
        self.topics.gps_position.publish(
            GpsPosition(
                r.t_rx_s,
                s.utc_s % SECONDS_PER_DAY,
                s.lat_deg,
                s.lon_deg,
                s.speed_mps or 0.0,
                s.course_deg or 0.0,
                mode if mode is not None else NO_FIX,
                s.satellites or 0,
            ),
            r.t_rx_s,
        )


class MagnetometerNode:
    """OS5000 `$OHPR` → Heading: the device's heading and the one from calibrated raw Mx, My
    (6.3; offsets then scalings from the calibration file, table 6.6 without one)."""

    def __init__(
        self,
        topics: Topics,
        driver: SentenceSource,
        calibration: Callable[[], CompassCalibration | None],
    ) -> None:
        self.topics = topics
        self._calibration = calibration
        self.readings = 0
        self.without_raw = 0
        driver.add_listener(self._on_sentence)

    def _on_sentence(self, r: Received) -> None:
        s = r.sentence
        if not isinstance(s, Ohpr):
            return
        if s.mx is None or s.my is None:
            self.without_raw += 1
            return
        cal = self._calibration()
        iron = cal.iron if cal is not None else WORKSHEET_IRON
        heading = to_internal_rad(heading_mag_deg(s.mx, s.my, iron))
        self.readings += 1
        self.topics.heading.publish(Heading(r.t_rx_s, s.heading_deg, heading, s.mx, s.my), r.t_rx_s)


class RobuRoc4Node:
    """The vehicle base: ROC4SetVelocity → Differential commands; statuses → topics."""

    def __init__(self, topics: Topics, driver: BaseDriver) -> None:
        self.topics = topics
        self.driver = driver
        self.feedback_ok = True
        driver.add_listener(self._on_event)
        topics.set_velocity.subscribe(self._on_command)

    def _on_command(self, cmd: Roc4Velocity) -> None:
        try:
            self.driver.set_command(cmd.v_mps, cmd.omega_radps)
        except RuntimeError as e:  # not started yet or already stopped
            log.debug("base command dropped: %s", e)

    def _on_event(self, ev: BaseEvent) -> None:
        t = self.topics
        if isinstance(ev, DifferentialSample):
            t.velocity.publish(Roc4Velocity(ev.t_s, ev.v_mps, ev.omega_radps), ev.t_s)
        elif isinstance(ev, LocalizationSample):
            t.position.publish(
                Roc4Position(ev.t_s, ev.x_m, ev.y_m, ev.heading_rad, ev.flags), ev.t_s
            )
        elif isinstance(ev, BatterySample):
            t.battery.publish(Roc4Battery(ev.t_s, int(ev.state), ev.remaining_pct), ev.t_s)
        elif isinstance(ev, IoCardSample):
            t.iocard.publish(
                Roc4IoCard(ev.t_s, ev.front_bumper, ev.rear_bumper, ev.gamepad_a), ev.t_s
            )
        elif isinstance(ev, FeedbackLost):
            self.feedback_ok = False
            log.warning("vehicle base silent for %.2f s", ev.silent_s)
        elif isinstance(ev, FeedbackRestored):
            self.feedback_ok = True
            log.info("vehicle base feedback restored after %.2f s", ev.silent_s)
