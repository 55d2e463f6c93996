"""Compass calibration: the calibration-mode heading offset (eq. 6.1), the mirrored-axis check,
a least-squares hard/soft-iron ellipse fit from a recorded turn, and the calibration file.

One file format for the whole project (TOML, docs/sensors.md):

    heading_offset_deg = 2.5                   # eq. 6.1 offset, CCW positive, added per eq. 6.2
    hard_iron = [36.5, -12.5]                  # subtracted from raw (Mx, My) first
    soft_iron = [[1.005, 0.0], [0.0, 0.851]]   # then applied; or scales [1.005, 0.851]
    source = "worksheet table 6.6"
    created = 2011-05-01T12:00:00Z

Parsing and writing are pure functions on strings; reading the file is the shell's business.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from enum import StrEnum
from typing import Any

import numpy as np

from altar.estimation.magnetometer import (
    WORKSHEET_IRON,
    IronCalibration,
    Matrix2,
    magnetometer_heading_rad,
)
from altar.geo import wrap_angle


class CalibrationError(ValueError):
    """A calibration file or a recorded turn that cannot give a calibration; names the cause."""


# ---- the calibration file ------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class CompassCalibration:
    """Everything the onboard chain needs to turn raw Mx, My into a heading."""

    heading_offset_deg: float = 0.0
    iron: IronCalibration = field(default_factory=IronCalibration)
    source: str = "worksheet table 6.6"
    created: datetime = datetime(2011, 6, 1, tzinfo=UTC)

    def __post_init__(self) -> None:
        if not math.isfinite(self.heading_offset_deg):
            raise CalibrationError(f"heading_offset_deg must be finite: {self.heading_offset_deg}")
        if self.created.tzinfo is None:
            raise CalibrationError(f"created must carry a UTC offset: {self.created.isoformat()}")

    @property
    def heading_offset_rad(self) -> float:
        return math.radians(self.heading_offset_deg)

    def heading_rad(self, mx: float, my: float, calibration_mode: bool = False) -> float:
        """Raw Mx, My → internal heading (rad CCW from east), offset added per eq. 6.2."""
        return magnetometer_heading_rad(
            mx, my, self.iron, self.heading_offset_rad, calibration_mode
        )


_KEYS = ("heading_offset_deg", "hard_iron", "soft_iron", "source", "created")


def parse_calibration(text: str) -> CompassCalibration:
    """TOML text → CompassCalibration. Every key is required; unknown keys are errors."""
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise CalibrationError(f"calibration file is not TOML: {e}") from e
    unknown = sorted(set(doc) - set(_KEYS))
    if unknown:
        raise CalibrationError(f"unknown calibration key(s): {', '.join(unknown)}")
    missing = [k for k in _KEYS if k not in doc]
    if missing:
        raise CalibrationError(f"calibration file lacks: {', '.join(missing)}")
    offset = _number(doc["heading_offset_deg"], "heading_offset_deg")
    hard = _vector(doc["hard_iron"], "hard_iron")
    soft = _soft_iron(doc["soft_iron"])
    source = doc["source"]
    if not isinstance(source, str):
        raise CalibrationError(f"source must be a string, got {source!r}")
    created = _datetime(doc["created"])
    try:
        iron = IronCalibration(hard, soft)
    except ValueError as e:
        raise CalibrationError(str(e)) from e
    return CompassCalibration(offset, iron, source, created)


def dump_calibration(cal: CompassCalibration) -> str:
    """CompassCalibration → TOML text that parse_calibration reads back exactly."""
    (a, b), (c, d) = cal.iron.soft_iron
    hx, hy = cal.iron.hard_iron
    created = cal.created.isoformat().replace("+00:00", "Z")
    return (
        "# ALTAR compass calibration (docs/sensors.md)\n"
        "# heading_offset_deg: eq. 6.1 offset, degrees CCW positive, added to the heading (6.2)\n"
        f"heading_offset_deg = {cal.heading_offset_deg!r}\n"
        "# calibrated (Mx, My) = soft_iron · ((Mx, My) − hard_iron)\n"
        f"hard_iron = [{hx!r}, {hy!r}]\n"
        f"soft_iron = [[{a!r}, {b!r}], [{c!r}, {d!r}]]\n"
        f"source = {_toml_string(cal.source)}\n"
        f"created = {created}\n"
    )


def _toml_string(s: str) -> str:
    out = s.replace("\\", "\\\\").replace('"', '\\"')
    out = "".join(ch if ch >= " " and ch != "\x7f" else f"\\u{ord(ch):04x}" for ch in out)
    return f'"{out}"'


def _number(v: Any, name: str) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise CalibrationError(f"{name} must be a finite number, got {v!r}")
    return float(v)


def _vector(v: Any, name: str) -> tuple[float, float]:
    if not isinstance(v, list) or len(v) != 2:
        raise CalibrationError(f"{name} must be a list of 2 numbers, got {v!r}")
    return _number(v[0], name), _number(v[1], name)


def _soft_iron(v: Any) -> Matrix2:
    if isinstance(v, list) and len(v) == 2 and all(isinstance(r, list) for r in v):
        r0, r1 = _vector(v[0], "soft_iron row"), _vector(v[1], "soft_iron row")
        return (r0, r1)
    if isinstance(v, list) and len(v) == 2:
        sx, sy = _vector(v, "soft_iron scales")
        return ((sx, 0.0), (0.0, sy))
    raise CalibrationError(f"soft_iron must be [[a, b], [c, d]] or scales [sx, sy], got {v!r}")


def _datetime(v: Any) -> datetime:
    if isinstance(v, str):
        try:
            v = datetime.fromisoformat(v)
        except ValueError as e:
            raise CalibrationError(f"created {v!r} is not an ISO 8601 date-time") from e
    if not isinstance(v, datetime):
        raise CalibrationError(f"created must be a date-time, got {v!r}")
    if v.tzinfo is None:
        raise CalibrationError(f"created {v.isoformat()} must carry a UTC offset (e.g. Z)")
    return v


# ---- calibration mode: heading offset, eq. 6.1 ---------------------------------------------


def circular_mean(angles_rad: Sequence[float]) -> float:
    """Mean direction of angles (rad), in (−π, π]; the arithmetic mean fails across ±π."""
    if not angles_rad:
        raise ValueError("circular mean of no angles")
    s = math.fsum(math.sin(a) for a in angles_rad)
    c = math.fsum(math.cos(a) for a in angles_rad)
    if math.hypot(s, c) < 1e-9 * len(angles_rad):
        raise ValueError("angles cancel out: no mean direction")
    return wrap_angle(math.atan2(s, c))


def circular_spread(angles_rad: Sequence[float]) -> float:
    """Circular standard deviation (rad): sqrt(−2 ln R), R the mean resultant length."""
    n = len(angles_rad)
    r = (
        math.hypot(
            math.fsum(math.sin(a) for a in angles_rad), math.fsum(math.cos(a) for a in angles_rad)
        )
        / n
    )
    return math.sqrt(max(0.0, -2.0 * math.log(max(r, 1e-300))))


@dataclass(frozen=True, slots=True)
class HeadingOffset:
    """Eq. 6.1: Θ_offset = Θ_true − Θ_magnetometer, with Θ_true the GPS mean (rad)."""

    offset_rad: float
    gps_heading_rad: float
    mag_heading_rad: float
    samples: int
    gps_spread_rad: float  # circular std of the GPS headings that were averaged

    @property
    def offset_deg(self) -> float:
        return math.degrees(self.offset_rad)


@dataclass(frozen=True, slots=True)
class OffsetParams:
    samples: int = 60  # 6.1.2: 60 successive read-outs
    min_speed_mps: float = 2.0  # 6.1.2: GPS heading is precise only when moving fast

    def __post_init__(self) -> None:
        if self.samples < 1 or not self.min_speed_mps >= 0:
            raise ValueError(f"bad offset estimator parameters {self!r}")


class HeadingOffsetEstimator:
    """Collects successive GPS headings above the speed limit; any slower one restarts it.

    `update` takes the GPS course and speed and the magnetometer heading of that moment
    (internal convention, without offset — eq. 6.2 calibration mode) and returns a
    HeadingOffset every time a full window of `samples` readings is complete.
    """

    def __init__(self, params: OffsetParams = OffsetParams()) -> None:
        self.params = params
        self._gps: list[float] = []
        self._mag: list[float] = []

    @property
    def collected(self) -> int:
        return len(self._gps)

    def reset(self) -> None:
        self._gps.clear()
        self._mag.clear()

    def update(
        self, gps_course_rad: float, gps_speed_mps: float, mag_heading_rad: float
    ) -> HeadingOffset | None:
        if not gps_speed_mps > self.params.min_speed_mps:
            self.reset()
            return None
        self._gps.append(gps_course_rad)
        self._mag.append(mag_heading_rad)
        if len(self._gps) < self.params.samples:
            return None
        gps_mean = circular_mean(self._gps)
        mag_mean = circular_mean(self._mag)
        result = HeadingOffset(
            wrap_angle(gps_mean - mag_mean),
            gps_mean,
            mag_mean,
            len(self._gps),
            circular_spread(self._gps),
        )
        self.reset()
        return result


# ---- mirrored-axis check -------------------------------------------------------------------


class MirrorVerdict(StrEnum):
    UNKNOWN = "unknown"  # not enough turning seen yet
    CONSISTENT = "consistent"
    MIRRORED = "mirrored"  # compass turns the other way: an axis sign is wrong


class MirrorCheck:
    """Do compass heading changes have the sign of GPS course changes?

    Each time the GPS course has turned `step_rad` from the last anchor (moving above
    `min_speed_mps`), the compass change over the same interval votes: same sign or opposite.
    A mirrored axis cannot be fixed by an offset; it is reported, never silently offset.
    """

    def __init__(
        self,
        step_rad: float = math.radians(10.0),
        min_speed_mps: float = 0.5,
        votes_needed: int = 3,
    ) -> None:
        self.step_rad = step_rad
        self.min_speed_mps = min_speed_mps
        self.votes_needed = votes_needed
        self.agree = 0
        self.disagree = 0
        self._anchor: tuple[float, float] | None = None

    def update(
        self, gps_course_rad: float, gps_speed_mps: float, mag_heading_rad: float
    ) -> MirrorVerdict:
        if not gps_speed_mps > self.min_speed_mps:
            self._anchor = None
            return self.verdict
        if self._anchor is None:
            self._anchor = (gps_course_rad, mag_heading_rad)
            return self.verdict
        d_gps = wrap_angle(gps_course_rad - self._anchor[0])
        if abs(d_gps) >= self.step_rad:
            d_mag = wrap_angle(mag_heading_rad - self._anchor[1])
            if d_mag * d_gps > 0:
                self.agree += 1
            elif d_mag * d_gps < 0:
                self.disagree += 1
            self._anchor = (gps_course_rad, mag_heading_rad)
        return self.verdict

    @property
    def verdict(self) -> MirrorVerdict:
        if self.disagree >= self.votes_needed and self.disagree > self.agree:
            return MirrorVerdict.MIRRORED
        if self.agree >= self.votes_needed and self.agree > self.disagree:
            return MirrorVerdict.CONSISTENT
        return MirrorVerdict.UNKNOWN


@dataclass(frozen=True, slots=True)
class CalibrationStatus:
    """What sensor calibration mode reports after each GPS reading."""

    collected: int
    needed: int
    mirror: MirrorVerdict
    offset: HeadingOffset | None  # the latest complete window; None while mirrored


class CalibrationMode:
    """Sensor calibration mode (6.1.2): the eq. 6.1 estimator plus the mirrored-axis check."""

    def __init__(
        self, params: OffsetParams = OffsetParams(), mirror: MirrorCheck | None = None
    ) -> None:
        self.estimator = HeadingOffsetEstimator(params)
        self.mirror = mirror if mirror is not None else MirrorCheck()
        self._latest: HeadingOffset | None = None

    def update(
        self, gps_course_rad: float, gps_speed_mps: float, mag_heading_rad: float
    ) -> CalibrationStatus:
        verdict = self.mirror.update(gps_course_rad, gps_speed_mps, mag_heading_rad)
        result = self.estimator.update(gps_course_rad, gps_speed_mps, mag_heading_rad)
        if result is not None:
            self._latest = result
        offset = None if verdict is MirrorVerdict.MIRRORED else self._latest
        return CalibrationStatus(
            self.estimator.collected, self.estimator.params.samples, verdict, offset
        )


# ---- hard/soft-iron fit from a recorded turn -----------------------------------------------


@dataclass(frozen=True, slots=True)
class IronFit:
    """Result of fit_iron: the calibration, its residual and the turn it saw."""

    iron: IronCalibration
    rms_residual: float  # of |calibrated| − radius, sensor units after calibration
    coverage_deg: float  # how much of the circle the calibrated points cover
    used: int  # points kept after outlier rejection


def fit_iron(
    points: Sequence[tuple[float, float]], radius: float = 100.0, min_coverage_deg: float = 270.0
) -> IronFit:
    """Least-squares ellipse through raw (Mx, My) of a turn → hard and soft iron.

    Fits A x² + B xy + C y² + D x + E y = 1 on points centred on their mean (so the origin
    is inside the ellipse), then maps the ellipse onto a circle of `radius` (6.3.1 uses 100)
    with the symmetric square root of its shape matrix: a rotation of the ellipse is not
    observable without a heading reference and is left to the heading offset of eq. 6.1.
    One refit drops points further than 3 RMS from the first fit (degauss spikes).
    """
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 10:
        raise CalibrationError(f"need at least 10 (Mx, My) points, got {len(pts)}")
    if not np.all(np.isfinite(pts)):
        raise CalibrationError("the recorded turn holds non-finite readings")
    if not radius > 0:
        raise CalibrationError(f"radius must be positive, got {radius}")
    iron, resid = _fit_once(pts, radius)
    rms = float(np.sqrt(np.mean(resid**2)))
    keep = np.abs(resid) <= max(3.0 * rms, 1e-9 * radius)
    if 10 <= keep.sum() < len(pts):
        pts = pts[keep]
        iron, resid = _fit_once(pts, radius)
        rms = float(np.sqrt(np.mean(resid**2)))
    cal = np.array([iron.apply(float(x), float(y)) for x, y in pts])
    coverage = _coverage_deg(np.arctan2(cal[:, 1], cal[:, 0]))
    if coverage < min_coverage_deg:
        raise CalibrationError(
            f"the turn covers {coverage:.0f}° of the circle; at least {min_coverage_deg:.0f}° "
            "is needed (turn slowly through a full circle)"
        )
    return IronFit(iron, rms, coverage, len(pts))


def _fit_once(pts: np.ndarray, radius: float) -> tuple[IronCalibration, np.ndarray]:
    mean = pts.mean(axis=0)
    scale = float(np.max(np.abs(pts - mean)))
    if scale == 0:
        raise CalibrationError("all readings are the same point")
    x, y = ((pts - mean) / scale).T  # normalised for conditioning
    design = np.column_stack([x * x, x * y, y * y, x, y])
    p, *_ = np.linalg.lstsq(design, np.ones_like(x), rcond=None)
    a, b, c, d, e = (float(v) for v in p)
    q = np.array([[a, b / 2], [b / 2, c]])
    if not (a > 0 and c > 0 and a * c - b * b / 4 > 0):
        raise CalibrationError("the readings do not lie on an ellipse (turn incomplete?)")
    centre = -0.5 * np.linalg.solve(q, np.array([d, e]))
    k = 1.0 + float(centre @ q @ centre)
    shape = q / k
    w, v = np.linalg.eigh(shape)
    soft = radius * (v @ np.diag(np.sqrt(w)) @ v.T) / scale
    hard = centre * scale + mean
    iron = IronCalibration(
        (float(hard[0]), float(hard[1])),
        ((float(soft[0, 0]), float(soft[0, 1])), (float(soft[1, 0]), float(soft[1, 1]))),
    )
    cal = (pts - hard) @ soft.T
    return iron, np.hypot(cal[:, 0], cal[:, 1]) - radius


def _coverage_deg(angles: np.ndarray) -> float:
    a = np.sort(np.mod(angles, 2 * np.pi))
    gaps = np.diff(np.concatenate([a, [a[0] + 2 * np.pi]]))
    return float(np.degrees(2 * np.pi - gaps.max()))


__all__ = [
    "WORKSHEET_IRON",
    "CalibrationError",
    "CalibrationMode",
    "CalibrationStatus",
    "CompassCalibration",
    "HeadingOffset",
    "HeadingOffsetEstimator",
    "IronFit",
    "MirrorCheck",
    "MirrorVerdict",
    "OffsetParams",
    "circular_mean",
    "circular_spread",
    "dump_calibration",
    "fit_iron",
    "parse_calibration",
]
