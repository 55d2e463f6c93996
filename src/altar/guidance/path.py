"""Path pieces a tracking controller follows: straight lines and planned corners.

Each piece is parameterised by arc length s from its start (m) and answers where its closest point
to a position is, and the pose and curvature at any s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from altar.planning.corner import Corner

Point = tuple[float, float]


@dataclass(frozen=True, slots=True)
class PathPoint:
    """A point of a path: position (m), tangent heading (rad), signed curvature (1/m)."""

    x_m: float
    y_m: float
    heading_rad: float
    curvature_per_m: float


class LinePiece:
    """The straight part of a segment between two corners."""

    def __init__(self, start: Point, end: Point) -> None:
        self.start = start
        self.end = end
        dx, dy = end[0] - start[0], end[1] - start[1]
        self.length_m = math.hypot(dx, dy)
        if self.length_m > 1e-9:
            self._ux, self._uy = dx / self.length_m, dy / self.length_m
        else:
            self._ux, self._uy = 1.0, 0.0
        self.heading_rad = math.atan2(self._uy, self._ux)

    def project(self, x: float, y: float, hint: float) -> float:
        return (x - self.start[0]) * self._ux + (y - self.start[1]) * self._uy

    def at(self, s: float) -> PathPoint:
        return PathPoint(
            self.start[0] + s * self._ux, self.start[1] + s * self._uy, self.heading_rad, 0.0
        )


class CornerPiece:
    """A planned corner, sampled; projection searches near the last known arc length."""

    def __init__(self, corner: Corner) -> None:
        self.corner = corner
        self.length_m = corner.length_m
        self._ds = corner.step_m
        self._n = len(corner.xs)

    def project(self, x: float, y: float, hint: float) -> float:
        c = self.corner
        xs, ys = c.xs, c.ys
        n = self._n
        i0 = round(min(max(hint, 0.0), self.length_m) / self._ds)
        window = int(0.6 / self._ds) + 1
        lo, hi = max(0, i0 - window), min(n - 1, i0 + window)
        best_i, best_d = i0, math.inf
        for i in range(lo, hi + 1):
            d = (xs[i] - x) ** 2 + (ys[i] - y) ** 2
            if d < best_d:
                best_d, best_i = d, i
        # Refine along the local tangent; beyond the ends extrapolate along it.
        h = c.headings[best_i]
        along = (x - xs[best_i]) * math.cos(h) + (y - ys[best_i]) * math.sin(h)
        s = best_i * self._ds + along
        if 0 < best_i < n - 1:
            s = max((best_i - 1) * self._ds, min((best_i + 1) * self._ds, s))
        return s

    def at(self, s: float) -> PathPoint:
        c = self.corner
        if s <= 0.0:
            h = c.headings[0]
            return PathPoint(c.xs[0] + s * math.cos(h), c.ys[0] + s * math.sin(h), h, 0.0)
        if s >= self.length_m:
            h = c.headings[-1]
            extra = s - self.length_m
            return PathPoint(c.xs[-1] + extra * math.cos(h), c.ys[-1] + extra * math.sin(h), h, 0.0)
        f = s / self._ds
        i = min(int(f), self._n - 2)
        g = f - i
        return PathPoint(
            c.xs[i] + (c.xs[i + 1] - c.xs[i]) * g,
            c.ys[i] + (c.ys[i + 1] - c.ys[i]) * g,
            c.headings[i] + (c.headings[i + 1] - c.headings[i]) * g,
            c.curvatures[i] + (c.curvatures[i + 1] - c.curvatures[i]) * g,
        )


Piece = LinePiece | CornerPiece


def lateral_error(p: PathPoint, x: float, y: float) -> float:
    """Signed offset of (x, y) from the path point, left of the tangent positive (m)."""
    return math.cos(p.heading_rad) * (y - p.y_m) - math.sin(p.heading_rad) * (x - p.x_m)
