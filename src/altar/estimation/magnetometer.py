"""Heading from the raw OS5000 magnetometer readings (worksheets 6.3, 6.3.1, 6.1.3).

The worksheets steer by the raw Mx, My (the compass's own azimuth fluctuates while driving):
calibrate them (offsets first, then scalings), take the angle θ_w of the calibrated vector in
[0, 2π) (6.3), read it in degrees as a compass heading (clockwise from north, table 6.5
`headingMag`), convert it to the internal convention (radians CCW from east, 6.1.3) and add the
heading offset found in calibration mode (eq. 6.2). Pure functions; no I/O.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from altar.geo import compass_deg_to_heading_rad, wrap_angle

Matrix2 = tuple[tuple[float, float], tuple[float, float]]


@dataclass(frozen=True, slots=True)
class IronCalibration:
    """calibrated = soft_iron · (raw − hard_iron), on (Mx, My) in the sensor's units.

    The defaults are table 6.6: X_off = 36.5, Y_off = −12.5, α = 1.005, β = 0.851 (a diagonal
    soft-iron matrix). The worksheet says "the offset is first applied followed by the
    scaling"; the offset is read as the centre of the raw ellipse, hence subtracted.
    """

    hard_iron: tuple[float, float] = (36.5, -12.5)
    soft_iron: Matrix2 = ((1.005, 0.0), (0.0, 0.851))

    def __post_init__(self) -> None:
        values = (*self.hard_iron, *self.soft_iron[0], *self.soft_iron[1])
        if len(self.hard_iron) != 2 or any(len(r) != 2 for r in self.soft_iron):
            raise ValueError(f"hard_iron must be 2 values and soft_iron 2×2, got {self!r}")
        if not all(math.isfinite(v) for v in values):
            raise ValueError(f"calibration values must be finite, got {values}")
        if abs(self._det()) < 1e-12:
            raise ValueError(f"soft_iron {self.soft_iron} is singular")

    @staticmethod
    def from_scales(x_off: float, y_off: float, alpha: float, beta: float) -> IronCalibration:
        """The worksheet's form: offsets X_off, Y_off and scalings α (X), β (Y)."""
        return IronCalibration((x_off, y_off), ((alpha, 0.0), (0.0, beta)))

    def _det(self) -> float:
        (a, b), (c, d) = self.soft_iron
        return a * d - b * c

    def apply(self, mx: float, my: float) -> tuple[float, float]:
        """Raw (Mx, My) → calibrated: offsets first, then scalings."""
        x, y = mx - self.hard_iron[0], my - self.hard_iron[1]
        (a, b), (c, d) = self.soft_iron
        return a * x + b * y, c * x + d * y

    def invert(self, x: float, y: float) -> tuple[float, float]:
        """Calibrated → raw (what a distorted sensor reads; the compass emulator uses this)."""
        (a, b), (c, d) = self.soft_iron
        det = self._det()
        rx, ry = (d * x - b * y) / det, (-c * x + a * y) / det
        return rx + self.hard_iron[0], ry + self.hard_iron[1]


#: Table 6.6 of the worksheets.
WORKSHEET_IRON = IronCalibration()


def mag_angle_rad(mx: float, my: float) -> float:
    """θ_w of worksheet 6.3: the angle of (Mx, My) in [0, 2π), written as the worksheet does.

    θ = atan(My/Mx); +π if Mx < 0; +2π if Mx > 0 and My < 0. The worksheet leaves Mx = 0 out:
    there θ_w is π/2 (My > 0) or 3π/2 (My < 0). Both zero has no direction: ValueError.
    """
    if mx == 0.0:
        if my == 0.0:
            raise ValueError("Mx = My = 0: the magnetic vector has no direction")
        return math.pi / 2 if my > 0 else 3 * math.pi / 2
    theta = math.atan(my / mx)
    if mx < 0:
        theta += math.pi
    elif my < 0:
        theta += 2 * math.pi
    return 0.0 if theta >= 2 * math.pi else theta


def heading_mag_deg(mx: float, my: float, iron: IronCalibration = WORKSHEET_IRON) -> float:
    """`headingMag` of table 6.5: θ_w of the calibrated vector in degrees, in [0, 360)."""
    x, y = iron.apply(mx, my)
    deg = math.degrees(mag_angle_rad(x, y)) % 360.0
    return 0.0 if deg >= 360.0 else deg


def to_internal_rad(compass_deg: float) -> float:
    """6.1.3: degrees clockwise from north in [0°, 360°) → radians CCW from east, (−π, π]."""
    return compass_deg_to_heading_rad(compass_deg)


def apply_heading_offset(heading_rad: float, offset_rad: float, calibration_mode: bool) -> float:
    """Eq. 6.2: the offset is added, except in sensor calibration mode (control mode 3)."""
    return wrap_angle(heading_rad if calibration_mode else heading_rad + offset_rad)


def magnetometer_heading_rad(
    mx: float,
    my: float,
    iron: IronCalibration = WORKSHEET_IRON,
    offset_rad: float = 0.0,
    calibration_mode: bool = False,
) -> float:
    """The whole chain: raw Mx, My → internal heading (rad CCW from east) the controller uses."""
    return apply_heading_offset(
        to_internal_rad(heading_mag_deg(mx, my, iron)), offset_rad, calibration_mode
    )
