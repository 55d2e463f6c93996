"""What the MAVLink vehicle's parts share: the robot they drive, what they send, who sent."""

from __future__ import annotations

from collections.abc import Hashable
from dataclasses import dataclass
from typing import Any, Protocol

from altar.runtime.topics import GpsPosition
from altar.server import RobotInterface


class MavRobot(RobotInterface, Protocol):
    """What the MAVLink vehicle needs beyond the MCC server's robot interface."""

    def gps_fix(self) -> GpsPosition | None:
        """The antenna's latest fix (for GPS_RAW_INT), None before the first."""
        ...

    def cursor(self) -> int:
        """The route cursor: the index of the active segment's start waypoint."""
        ...

    def select_segment(self, index: int) -> None:
        """Put the cursor on segment `index` (clamped to the route)."""
        ...


@dataclass(frozen=True, slots=True)
class Send:
    """A message for one link (the shell packs it with that link's codec and signing)."""

    link: Hashable
    msg: Any


#: A ground station: ("gcs", sysid, compid, link).
GcsKey = tuple[str, int, int, Hashable]
