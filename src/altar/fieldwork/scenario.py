"""A scenario's `[field]` table (simulation.md, "Keys other open issues add"): the route planned
from a field file instead of typed waypoints."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from altar.field.boundary import FieldError, LocalField
from altar.field.estimate import TimeEstimate, estimate_time
from altar.field.plan import FieldPlan, PlanError, PlanRequest, plan_field
from altar.fieldwork.files import load_local_field
from altar.vehicle.params import ROBUROC4, VehicleParams

FIELD_KEYS = {"file", "width_m", "headland_passes", "angle_deg", "pattern", "part"}


@dataclass(frozen=True, slots=True)
class FieldRun:
    """What a scenario's [field] made: the settings, the field and its plan."""

    file: str
    width_m: float
    headland_passes: int | None
    angle_deg: float | None
    pattern: str
    local: LocalField = field(repr=False, compare=False)
    plan: FieldPlan = field(repr=False, compare=False)
    estimate: TimeEstimate = field(repr=False, compare=False)

    @property
    def origin(self) -> tuple[float, float]:
        return self.local.origin


class FieldTableError(ValueError):
    def __init__(self, key: str, problem: str) -> None:
        super().__init__(problem)
        self.key = key
        self.problem = problem


def _number(value: Any, key: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise FieldTableError(key, f"must be a number, got {value!r}")
    return float(value)


def parse_field_table(
    data: Any,
    source: str,
    origin: tuple[float, float] | None,
    speed_scale: float = 1.0,
    vehicle: VehicleParams = ROBUROC4,
) -> FieldRun:
    """Plan the [field] table of a scenario read from `source` (raises FieldTableError)."""
    if not isinstance(data, Mapping):
        raise FieldTableError("field", f"must be a table, got {data!r}")
    for k in data:
        if k not in FIELD_KEYS:
            raise FieldTableError(
                f"field.{k}", f"unknown key (allowed: {', '.join(sorted(FIELD_KEYS))})"
            )
    if "file" not in data or not isinstance(data["file"], str):
        raise FieldTableError("field.file", "needs the field file (relative to the scenario)")
    if "width_m" not in data:
        raise FieldTableError("field.width_m", "needs the implement's working width in metres")
    width = _number(data["width_m"], "field.width_m")
    passes = data.get("headland_passes")
    if passes is not None and (isinstance(passes, bool) or not isinstance(passes, int)):
        raise FieldTableError("field.headland_passes", f"must be an integer, got {passes!r}")
    angle_raw = data.get("angle_deg", "auto")
    angle = None if angle_raw == "auto" else _number(angle_raw, "field.angle_deg")
    pattern = data.get("pattern", "auto")
    if not isinstance(pattern, str):
        raise FieldTableError("field.pattern", f"must be a string, got {pattern!r}")
    part = data.get("part")
    if part is not None and (isinstance(part, bool) or not isinstance(part, int)):
        raise FieldTableError("field.part", f"must be an integer, got {part!r}")
    base = Path(source).parent if not source.startswith("<") else Path.cwd()
    path = Path(data["file"])
    if not path.is_absolute():
        path = base / path
    try:
        local = load_local_field(path, part, origin)
        req = PlanRequest(width, passes, angle, pattern)
        plan = plan_field(local.polygon, req, vehicle)
    except (FieldError, PlanError) as e:
        raise FieldTableError("field", str(e)) from None
    est = estimate_time(plan.waypoints, plan.kinds, vehicle, speed_scale)
    return FieldRun(str(path), width, passes, angle, pattern, local, plan, est)
