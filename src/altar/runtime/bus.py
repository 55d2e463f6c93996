"""A small typed in-process topic bus (ROS topics of table 6.2, services of table 6.3).

Publishing calls every subscriber synchronously and keeps the latest message with the robot time
it was published at, so a node can both react to messages and read the latest one.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Generic, TypeVar

T = TypeVar("T")


class Topic(Generic[T]):
    """One named topic of messages of one type."""

    def __init__(self, name: str) -> None:
        self.name = name
        self.latest: T | None = None
        self.latest_t_s: float | None = None
        self.count = 0
        self._subscribers: list[Callable[[T], None]] = []

    def publish(self, message: T, t_s: float) -> None:
        self.latest = message
        self.latest_t_s = t_s
        self.count += 1
        for callback in list(self._subscribers):
            callback(message)

    def subscribe(self, callback: Callable[[T], None]) -> Callable[[], None]:
        """Call `callback` with every message; returns the function that unsubscribes."""
        self._subscribers.append(callback)
        return lambda: self._subscribers.remove(callback)

    def age_s(self, now_s: float) -> float:
        """Seconds since the latest message (inf when none yet)."""
        return float("inf") if self.latest_t_s is None else now_s - self.latest_t_s
