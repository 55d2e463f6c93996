"""True ⇄ base units and the rescaled odometry (worksheet 4.2/4.3: true = base × 1.3)."""

from __future__ import annotations

import itertools
import math

import pytest

from altar.pure import OdometryPose, rescale_odometry, to_base, to_true
from altar.vehicle import ROBUROC4


def test_wheel_factor_round_trip() -> None:
    k = ROBUROC4.wheel_factor
    assert k == 1.3
    assert to_true(2.0, k) == pytest.approx(2.6)
    assert to_base(2.6, k) == pytest.approx(2.0)
    with pytest.raises(ValueError, match="wheel_factor"):
        rescale_odometry(OdometryPose(0, 0, 0), OdometryPose(0, 0, 0), OdometryPose(0, 0, 0), 0.0)


def _integrate(v: float, w: float, dt: float, n: int, pose: OdometryPose) -> list[OdometryPose]:
    out = [pose]
    x, y, th = pose.x_m, pose.y_m, pose.heading_rad
    for _ in range(n):
        mid = th + w * dt / 2
        x, y, th = x + v * math.cos(mid) * dt, y + v * math.sin(mid) * dt, th + w * dt
        out.append(OdometryPose(x, y, math.remainder(th, 2 * math.pi)))
    return out


@pytest.mark.parametrize(("v", "w"), [(1.0, 0.0), (1.0, 0.5), (0.3, -2.0), (0.0, 1.5), (-0.5, 0.2)])
def test_rescaled_odometry_recovers_the_true_path(v: float, w: float) -> None:
    k, dt, n = 1.3, 0.05, 200  # 10 s of 20 Hz Localization statuses
    start = OdometryPose(0.0, 0.0, 0.0)
    true_path = _integrate(v, w, dt, n, start)
    base_path = _integrate(v / k, w / k, dt, n, start)  # the base under-reads v and ω alike
    pose = start
    for prev, new in itertools.pairwise(base_path):
        pose = rescale_odometry(pose, prev, new, k)
    truth = true_path[-1]
    assert pose.x_m == pytest.approx(truth.x_m, abs=1e-9)
    assert pose.y_m == pytest.approx(truth.y_m, abs=1e-9)
    assert math.remainder(pose.heading_rad - truth.heading_rad, 2 * math.pi) == pytest.approx(
        0.0, abs=1e-9
    )
    # On a straight leg the raw base odometry is exactly true ÷ k.
    if w == 0.0:
        assert base_path[-1].x_m == pytest.approx(truth.x_m / k)
