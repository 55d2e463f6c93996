"""The MAVLink parameters: a small, real set, each read from and written to the running robot.

Ids are at most 16 characters (the PARAM_VALUE field). A writable parameter validates its range
and applies at once; a read-only one refuses PARAM_SET (the value is re-sent unchanged, and a
STATUSTEXT says why).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass

MAX_ID_CHARS = 16


@dataclass(frozen=True, slots=True)
class Param:
    """One parameter: its id, what it means, how to read it and (if writable) to write it."""

    param_id: str
    meaning: str
    get: Callable[[], float]
    set: Callable[[float], None] | None = None
    min_value: float = -math.inf
    max_value: float = math.inf

    def __post_init__(self) -> None:
        if not 0 < len(self.param_id) <= MAX_ID_CHARS or not self.param_id.isascii():
            raise ValueError(f"parameter id {self.param_id!r} is not 1–16 ASCII characters")

    @property
    def writable(self) -> bool:
        return self.set is not None


class ParamError(ValueError):
    """A refused PARAM_SET: unknown id, read-only, or a value out of its range."""


class ParamTable:
    """The ordered parameter set (the order gives PARAM_VALUE's param_index)."""

    def __init__(self, params: Sequence[Param]) -> None:
        ids = [p.param_id for p in params]
        if len(set(ids)) != len(ids):
            raise ValueError(f"duplicate parameter ids in {ids}")
        self._params = list(params)
        self._index = {p.param_id: i for i, p in enumerate(self._params)}
        #: Told (id, value in force) after every accepted set: the runtime keeps parameters.
        self.on_set: Callable[[str, float], None] | None = None

    def __len__(self) -> int:
        return len(self._params)

    def __iter__(self) -> Iterator[Param]:
        return iter(self._params)

    def index(self, param_id: str) -> int | None:
        return self._index.get(param_id)

    def at(self, index: int) -> Param | None:
        return self._params[index] if 0 <= index < len(self._params) else None

    def set(self, param_id: str, value: float) -> float:
        """Validate and apply; return the value now in force. Raises ParamError."""
        i = self._index.get(param_id)
        if i is None:
            raise ParamError(f"unknown parameter {param_id!r}")
        p = self._params[i]
        if p.set is None:
            raise ParamError(f"{param_id} is read-only")
        if not math.isfinite(value) or not p.min_value <= value <= p.max_value:
            raise ParamError(
                f"{param_id} = {value!r} is outside [{p.min_value:g}, {p.max_value:g}]"
            )
        p.set(value)
        now = p.get()
        if self.on_set is not None:
            self.on_set(param_id, now)
        return now
