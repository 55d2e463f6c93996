"""Route semantics shared by robot and MCC: the 0.1 m merge of Add waypoint."""

from __future__ import annotations

import math
from collections.abc import Iterable

from altar.geo import LocalFrame

#: A waypoint closer than this to the previous one is accepted and merged into it (not appended).
MERGE_DISTANCE_M = 0.1


def is_merged(frame: LocalFrame, previous: tuple[float, float], new: tuple[float, float]) -> bool:
    """Whether `new` (lat, lon) merges into `previous` (closer than 0.1 m)."""
    x0, y0 = frame.to_local(*previous)
    x1, y1 = frame.to_local(*new)
    return math.hypot(x1 - x0, y1 - y0) < MERGE_DISTANCE_M


def merged_route(points: Iterable[tuple[float, float]]) -> list[tuple[float, float]]:
    """The list a robot holds after adding `points` in order to an empty list (lat, lon degrees).

    Distances are measured in the local frame of the first point; the robot measures them in its
    mission frame, which agrees to well under a millimetre within the 2 km mission radius.
    """
    out: list[tuple[float, float]] = []
    frame: LocalFrame | None = None
    for p in points:
        if frame is None:
            frame = LocalFrame.at(*p)
        elif is_merged(frame, out[-1], p):
            continue
        out.append(p)
    return out
