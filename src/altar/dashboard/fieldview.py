"""The dashboard's field work: a field file, its plan, the draft route, the fence and coverage.

Plain state in the map's local metres, no I/O: the app hands it a file's text, planning
parameters or a route file, and poses as they arrive; it answers with JSON-ready messages.
The planner is the pure one of `altar field plan`; the fence is `altar robot --geofence`'s.

`Coverage` is one robot's painted coverage: the implement's strip (the plan's width, centred)
swept along the poses while the robot drives a working segment in auto; which segments are
working, per robot, is `fleetview`'s.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import shapely
from shapely.geometry import LineString, MultiPolygon, Polygon
from shapely.geometry.base import BaseGeometry

from altar.field.boundary import FieldError, to_local
from altar.field.coverage import GRID_M
from altar.field.estimate import estimate_time
from altar.field.formats import parse_field
from altar.field.plan import FieldPlan, PlanError, PlanRequest, plan_field
from altar.geo import GeoError, LocalFrame
from altar.mission.routefile import RouteFileError, parse_route
from altar.runtime.planner_node import PlannerConfig
from altar.vehicle import ROBUROC4

XY = tuple[float, float]
LatLon = tuple[float, float]

#: Two routes are the same when every waypoint is within this (m): the robot stores lat/lon as
#: f64, so a sent plan comes back exact; this only absorbs rounding in a CSV.
SAME_ROUTE_M = 0.05
#: Coverage drawn for the page is simplified to this (m).
COVER_SIMPLIFY_M = 0.02


def _xy(points: Any) -> list[list[float]]:
    return [[round(float(p[0]), 3), round(float(p[1]), 3)] for p in points]


def _polygons(geom: BaseGeometry) -> list[dict[str, Any]]:
    """Polygons as {exterior: [[x, y]…], holes: [[[x, y]…]…]} for Leaflet."""
    if isinstance(geom, Polygon):
        parts = [] if geom.is_empty else [geom]
    elif isinstance(geom, MultiPolygon):
        parts = list(geom.geoms)
    else:
        parts = [g for g in getattr(geom, "geoms", []) if isinstance(g, Polygon)]
    return [
        {"exterior": _xy(p.exterior.coords), "holes": [_xy(h.coords) for h in p.interiors]}
        for p in parts
        if not p.is_empty
    ]


@dataclass(frozen=True, slots=True)
class PlanForm:
    """The page's planning form: width (m), angle (degrees or None = auto), pattern, passes."""

    width_m: float
    angle_deg: float | None = None
    pattern: str = "auto"
    headland_passes: int | None = None

    @staticmethod
    def parse(args: dict[str, Any]) -> PlanForm:
        def number(name: str) -> float:
            value = args.get(name)
            try:
                v = float(value)  # type: ignore[arg-type]
            except (TypeError, ValueError):
                raise PlanError(f"{name} {value!r} is not a number") from None
            if not math.isfinite(v):
                raise PlanError(f"{name} {value!r} is not a number")
            return v

        angle = args.get("angle", "auto")
        passes = args.get("headland_passes", "auto")
        return PlanForm(
            width_m=number("width"),
            angle_deg=None if str(angle).strip().lower() in ("", "auto") else number("angle"),
            pattern=str(args.get("pattern", "auto")),
            headland_passes=None
            if str(passes).strip().lower() in ("", "auto")
            else int(number("headland_passes")),
        )


class Coverage:
    """The implement's strips swept along the working poses, unioned."""

    def __init__(self, width_m: float, field: Polygon | None) -> None:
        self.width_m = width_m
        self.field = field
        self.covered: BaseGeometry = Polygon()
        self._run: list[XY] = []  # poses of the working pass being driven
        self._flushed = 0  # how many of them are in `covered`
        self._pending: list[BaseGeometry] = []  # swept, not yet taken for the pages
        self.version = 0

    def pose(self, x: float, y: float, working: bool) -> None:
        if not working:
            self._flush()
            self._run = []
            self._flushed = 0
            return
        if self._run and math.dist(self._run[-1], (x, y)) < 0.05:
            return
        self._run.append((x, y))

    def _flush(self) -> BaseGeometry | None:
        """Sweep the poses added since the last flush; the new strip, or None."""
        start = max(0, self._flushed - 1)  # the strip joins the last one without a gap
        pts = self._run[start:]
        if len(pts) < 2:
            return None
        strip = LineString(pts).buffer(self.width_m / 2.0, cap_style="flat", join_style="round")
        self._flushed = len(self._run)
        if strip.is_empty:
            return None
        self.covered = shapely.union(self.covered, strip, grid_size=GRID_M)
        self.version += 1
        # Kept for take_new: a pass that ends between two takes still reaches the pages.
        self._pending.append(strip)
        return strip

    def take_new(self) -> list[dict[str, Any]]:
        """The strips swept since the last call, as polygons for the page."""
        self._flush()
        strips, self._pending = self._pending, []
        return [p for s in strips for p in _polygons(shapely.simplify(s, COVER_SIMPLIFY_M))]

    def figures(self) -> dict[str, Any]:
        covered_m2 = float(self.covered.area)
        out: dict[str, Any] = {"covered_m2": round(covered_m2, 2), "ratio": None}
        if self.field is not None and self.field.area > 0:
            inside = float(shapely.intersection(self.covered, self.field).area)
            out["ratio"] = round(inside / float(self.field.area), 5)
        return out

    def full(self) -> list[dict[str, Any]]:
        """Everything covered so far, the pass being driven included (nothing is committed:
        the other pages still get the pending strip from `take_new`)."""
        covered = self.covered
        pts = self._run[max(0, self._flushed - 1) :]
        if len(pts) >= 2:
            strip = LineString(pts).buffer(self.width_m / 2.0, cap_style="flat")
            covered = shapely.union(covered, strip, grid_size=GRID_M)
        return _polygons(shapely.simplify(covered, COVER_SIMPLIFY_M))


class FieldView:
    """What the page shows of field work, in the map frame of `Telemetry`."""

    def __init__(self, planner: PlannerConfig | None = None) -> None:
        self.planner = planner or PlannerConfig()
        self.source: str | None = None
        self.field: Polygon | None = None
        self.plan: FieldPlan | None = None
        self.summary: dict[str, Any] | None = None
        #: The route the page would send: the plan's, or a loaded route file's (map metres).
        self.draft: list[XY] = []
        self.draft_source = ""
        self.draft_kinds: tuple[str, ...] = ()
        #: The geofence (lat, lon rings), drawn once the map has a frame.
        self.fence: tuple[tuple[LatLon, ...], tuple[tuple[LatLon, ...], ...]] | None = None
        self.fence_source = ""
        self.version = 0

    # ---------------------------------------------------------------- inputs
    def load_field(self, text: str, name: str, frame: LocalFrame | None) -> LatLon:
        """Parse a field file; returns its first vertex (the frame to fix if the map has none).

        FieldError names the problem; nothing changes then."""
        boundary = parse_field(text, name)
        origin = (
            (frame.origin_lat_deg, frame.origin_lon_deg)
            if frame is not None
            else boundary.first_vertex
        )
        part = 1 if len(boundary.parts) > 1 else None  # several polygons: the first one
        local = to_local(boundary, part, origin)
        self.source = name + (f" (polygon 1 of {len(boundary.parts)})" if part else "")
        self.field = local.polygon
        self.plan = None
        self.summary = None
        self.draft, self.draft_kinds, self.draft_source = [], (), ""
        self.version += 1
        return origin

    def plan_field(self, form: PlanForm) -> FieldPlan:
        """Plan the loaded field (PlanError / FieldError say why not); the plan is the draft."""
        if self.field is None:
            raise PlanError("load a field file first")
        req = PlanRequest(
            width_m=form.width_m,
            headland_passes=form.headland_passes,
            angle_deg=form.angle_deg,
            pattern=form.pattern,
            max_waypoints=self.planner.capacity,
            max_waypoint_distance_m=self.planner.max_waypoint_distance_m,
        )
        return plan_field(self.field, req, ROBUROC4)

    def set_plan(self, plan: FieldPlan) -> None:
        est = estimate_time(plan.waypoints, plan.kinds, ROBUROC4)
        self.plan = plan
        self.summary = {
            "rows": len(plan.rows),
            "waypoints": len(plan.waypoints),
            "distance_m": round(est.distance_m, 1),
            "work_time_s": round(est.work_time_s, 1),
            "turn_time_s": round(est.turn_time_s, 1),
            "angle_deg": round(plan.angle_deg, 2),
            "pattern": plan.pattern,
            "headland_passes": plan.headland_passes,
            "width_m": plan.width_m,
            "field_m2": round(plan.field_m2, 1),
        }
        self.draft = [(float(x), float(y)) for x, y in plan.waypoints]
        self.draft_kinds = plan.kinds
        self.draft_source = "plan"
        self.version += 1

    def load_route(self, text: str, name: str, frame: LocalFrame | None) -> list[LatLon]:
        """A route file as the draft; returns its (lat, lon) points. RouteFileError if bad."""
        points = parse_route(text, name, toml=name.lower().endswith(".toml"))
        if len(points) < 1:
            raise RouteFileError(f"{name}: no waypoints")
        if frame is None:
            frame = LocalFrame.at(*points[0])
        try:
            self.draft = [frame.to_local(lat, lon) for lat, lon in points]
        except GeoError as e:
            raise RouteFileError(f"{name}: {e}") from None
        self.draft_kinds = ()
        self.draft_source = name
        self.version += 1
        return points

    def set_fence(
        self,
        exterior: tuple[LatLon, ...],
        holes: tuple[tuple[LatLon, ...], ...],
        source: str,
    ) -> None:
        self.fence = (exterior, holes)
        self.fence_source = source
        self.version += 1

    def sent(self) -> bool:
        """The draft is on a robot now; True when it is the plan (its coverage starts afresh)."""
        self.version += 1
        return self.plan is not None and self.draft_source == "plan"

    # ---------------------------------------------------------------- route matching
    def working_kinds(self, route_xy: Sequence[XY | None]) -> tuple[str, ...] | None:
        """The plan's segment kinds when the robot holds the plan's route, else None."""
        plan = self.plan
        if plan is None or len(route_xy) != len(plan.waypoints):
            return None
        for p, q in zip(route_xy, plan.waypoints, strict=True):
            if p is None or math.dist(p, q) > SAME_ROUTE_M:
                return None
        return plan.kinds

    # ---------------------------------------------------------------- output
    def message(self, frame: LocalFrame | None) -> dict[str, Any]:
        """Everything but coverage: field, headlands, rows, draft route, plan figures, fence."""
        msg: dict[str, Any] = {
            "type": "field",
            "source": self.source,
            "field": None if self.field is None else _polygons(self.field),
            "field_m2": None if self.field is None else round(float(self.field.area), 1),
            "headlands": [],
            "rows": [],
            "summary": self.summary,
            "draft": {"source": self.draft_source, "points": _xy(self.draft)},
            "draft_kinds": list(self.draft_kinds),
            "geofence": None,
        }
        if self.plan is not None:
            msg["headlands"] = [_xy(r) for r in self.plan.headlands]
            msg["rows"] = [_xy(r) for r in self.plan.rows]
        if self.fence is not None and frame is not None:
            ext, holes = self.fence
            try:
                msg["geofence"] = {
                    "source": self.fence_source,
                    "exterior": _xy([frame.to_local(*p) for p in ext]),
                    "holes": [_xy([frame.to_local(*p) for p in h]) for h in holes],
                }
            except GeoError:
                msg["geofence"] = None
        return msg


__all__ = ["Coverage", "FieldError", "FieldView", "PlanError", "PlanForm", "RouteFileError"]
