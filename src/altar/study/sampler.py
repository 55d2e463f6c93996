"""Draws of a distribution: draw i is a pure function of (seed, i), written as a scenario document.

Each key draws from its own random stream, seeded by (seed, i, the key's name): the streams do not
depend on the file's order or on the other keys, so dropping [sensors] (ideal sensors) leaves the
routes, starts and mud of every draw exactly as they were, and adding a key shifts nothing else.
"""

from __future__ import annotations

import math
import zlib
from typing import Any

import numpy as np

from altar.study.distribution import (
    Distribution,
    DistributionError,
    Table,
    Value,
    sample,
)

SEED_MAX = 2**31 - 1


def stream(seed: int, run: int, key: str) -> np.random.Generator:
    """The random stream of one key of draw `run` (crc32: stable across processes and runs)."""
    return np.random.default_rng(np.random.SeedSequence([seed, run, zlib.crc32(key.encode())]))


def draw(dist: Distribution, seed: int, run: int) -> dict[str, Any]:
    """Draw `run` of the distribution at `seed` as a version-2 scenario document (plain data)."""
    if seed < 0 or run < 0:
        raise ValueError(f"seed and run must be ≥ 0, got {seed}, {run}")
    d = _Draw(dist, seed, run)
    waypoints = d.route()
    doc: dict[str, Any] = {
        "name": f"{dist.name} #{run}",
        "seed": int(stream(seed, run, "seed").integers(SEED_MAX, endpoint=True)),
    }
    doc.update(d.table(dist.scenario, "scenario"))
    doc["waypoints"] = [[x, y] for x, y in waypoints]
    doc["start"] = d.start(waypoints)
    sensors = d.table(dist.sensors, "sensors")
    vehicle = d.table(dist.vehicle, "vehicle")
    patch = d.mud(waypoints)
    if patch is not None:
        patches = vehicle.get("yaw_slip_patches", [])
        if not isinstance(patches, list):
            raise d.fail("vehicle.yaw_slip_patches", f"must be an array, drew {patches!r}")
        vehicle["yaw_slip_patches"] = [*patches, patch]  # last: the mud wins where it is
    robot = d.errors(sensors)
    for key, table in (("sensors", sensors), ("vehicle", vehicle), ("robot", robot)):
        if table:
            doc[key] = table
    return doc


class _Draw:
    def __init__(self, dist: Distribution, seed: int, run: int) -> None:
        self.dist = dist
        self.seed = seed
        self.run = run

    def fail(self, key: str, problem: str) -> DistributionError:
        return DistributionError(f"{self.dist.source} draw {self.run}", key, problem)

    def rng(self, key: str) -> np.random.Generator:
        return stream(self.seed, self.run, key)

    def one(self, value: Value, key: str) -> Any:
        return sample(value, self.rng(key))

    def number(self, x: Any, key: str) -> float:
        if isinstance(x, bool) or not isinstance(x, int | float) or not math.isfinite(x):
            raise self.fail(key, f"must be a finite number, drew {x!r}")
        return float(x)

    def table(self, t: Table, name: str) -> dict[str, Any]:
        return {k: self.one(v, f"{name}.{k}") for k, v in t.entries}

    def route(self) -> list[tuple[float, float]]:
        r = self.dist.route
        rng = self.rng("route")  # one stream: the segments' lengths and turns follow each other
        n = sample(r.segments, rng)
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise self.fail("route.segments", f"must be an integer ≥ 1, drew {n!r}")
        heading = math.radians(self.number(sample(r.heading_deg, rng), "route.heading_deg"))
        points = [(0.0, 0.0)]
        for k in range(n):
            if k:
                turn = self.number(sample(r.turn_deg, rng), "route.turn_deg")
                heading += math.radians(turn) * (1.0 if rng.random() < 0.5 else -1.0)
            length = self.number(sample(r.length_m, rng), "route.length_m")
            if length <= 0.0:
                raise self.fail("route.length_m", f"must be > 0, drew {length!r}")
            x, y = points[-1]
            points.append((x + length * math.cos(heading), y + length * math.sin(heading)))
        return points

    def start(self, waypoints: list[tuple[float, float]]) -> dict[str, Any]:
        s = self.dist.start
        (x0, y0), (x1, y1) = waypoints[0], waypoints[1]
        h = math.atan2(y1 - y0, x1 - x0)
        ux, uy = math.cos(h), math.sin(h)
        lateral = self.number(self.one(s.lateral_m, "start.lateral_m"), "start.lateral_m")
        along = self.number(self.one(s.along_m, "start.along_m"), "start.along_m")
        offset = self.number(
            self.one(s.heading_offset_deg, "start.heading_offset_deg"), "start.heading_offset_deg"
        )
        heading = (math.degrees(h) + offset + 180.0) % 360.0 - 180.0
        out: dict[str, Any] = {
            "x": x0 + along * ux - lateral * uy,  # lateral: to the left of the first segment
            "y": y0 + along * uy + lateral * ux,
            "heading_deg": heading,
        }
        if s.v_mps is not None:
            out["v_mps"] = self.number(self.one(s.v_mps, "start.v_mps"), "start.v_mps")
        return out

    def mud(self, waypoints: list[tuple[float, float]]) -> dict[str, Any] | None:
        m = self.dist.mud
        if m is None:
            return None
        rng = self.rng("mud")
        # Every part is drawn whether or not the patch is laid, so the stream never shifts.
        p = self.number(sample(m.probability, rng), "mud.probability")
        laid = rng.random() < p
        half = self.number(sample(m.half_size_m, rng), "mud.half_size_m")
        slip = self.number(sample(m.yaw_slip, rng), "mud.yaw_slip")
        if not 0.0 <= p <= 1.0:
            raise self.fail("mud.probability", f"must be in [0, 1], drew {p!r}")
        if half <= 0.0:
            raise self.fail("mud.half_size_m", f"must be > 0, drew {half!r}")
        if not laid:
            return None
        (x0, y0), (x1, y1) = waypoints[0], waypoints[1]
        cx, cy = (x0 + x1) / 2.0, (y0 + y1) / 2.0
        return {"x": [cx - half, cx + half], "y": [cy - half, cy + half], "yaw_slip": slip}

    def errors(self, sensors: dict[str, Any]) -> dict[str, Any]:
        e = self.dist.errors
        robot: dict[str, Any] = {}
        if e.antenna_m is not None:
            offset = self.one(e.antenna_m, "errors.antenna_m")
            truth = sensors.get("gps_antenna_m", [0.0, 0.0])
            pairs = (offset, truth)
            if not all(isinstance(v, list) and len(v) == 2 for v in pairs):
                raise self.fail(
                    "errors.antenna_m", f"needs [dx, dy] and a true [x, y], drew {offset!r}"
                )
            robot["gps_antenna_m"] = [
                self.number(t, "sensors.gps_antenna_m") + self.number(o, "errors.antenna_m")
                for t, o in zip(truth, offset, strict=True)
            ]
        if e.wheel_factor is not None:
            robot["wheel_factor"] = self.number(
                self.one(e.wheel_factor, "errors.wheel_factor"), "errors.wheel_factor"
            )
        return robot
