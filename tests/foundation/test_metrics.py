"""Metrics on hand-made trajectories: membership, acquisition, overshoot, reversals."""

from __future__ import annotations

import math

import pytest

from altar.sim.metrics import score
from altar.sim.trajectory import Trajectory


def _traj(points, v=1.0, dt=0.01, wheels=None):
    tr = Trajectory()
    for i, (x, y, h) in enumerate(points):
        vl, vr = wheels[i] if wheels else (v, v)
        tr.append(i * dt, x, y, h, (vl + vr) / 2, 0.0, vl, vr, 0, 1)
    return tr


def test_straight_line_on_the_route_scores_zero_and_stops():
    pts = [(0.01 * i, 0.0, 0.0) for i in range(1001)] + [(10.0, 0.0, 0.0)] * 60
    speeds = [(1.0, 1.0)] * 1001 + [(0.0, 0.0)] * 60
    m = score(_traj(pts, wheels=speeds), [(0, 0), (10, 0)], 300).metrics
    assert m["max_xte_m"] == 0.0 and m["stop_error_m"] == 0.0 and m["reached"]
    assert m["route_time_s"] == pytest.approx(10.01)
    assert m["wheel_reversals"] == 0


def test_overshoot_counts_the_side_opposite_the_approach():
    # Approach segment 0 from the left (+y), cross, swing 0.2 m to the right, settle.
    pts = []
    for i in range(2000):
        x = 0.01 * i
        if x <= 1.0:
            y = 0.3 * (1.0 - x)
        elif x <= 2.0:
            y = -0.2 * math.sin(math.pi * (x - 1.0))
        else:
            y = 0.0
        pts.append((x, y, 0.0))
    m = score(_traj(pts), [(0, 0), (40, 0)], 300).metrics
    s = m["segments"][0]
    assert s["acquired"]
    assert m["max_overshoot_m"] == pytest.approx(0.2, abs=1e-4)
    # The approach (before acquisition, 0.3 m out) is not scored.
    assert m["max_xte_m"] == pytest.approx(0.2, abs=1e-4)


def test_heading_aware_acquisition():
    # On the line but facing away: not acquired.
    pts = [(5.0 - 0.01 * i, 0.0, math.pi) for i in range(300)]
    m = score(_traj(pts), [(0, 0), (40, 0)], 300).metrics
    assert m["segments"][0]["acquired"] is False


def test_wheel_reversal_episodes_and_reverse_time():
    wheels = [(0.5, 0.5)] * 10 + [(-0.1, 0.5)] * 10 + [(0.5, 0.5)] * 10 + [(0.2, -0.2)] * 5
    wheels += [(-0.3, -0.3)] * 20
    pts = [(0.0, 0.0, 0.0)] * len(wheels)
    m = score(_traj(pts, wheels=wheels), [(0, 0), (10, 0)], 300).metrics
    assert m["wheel_reversals"] == 2
    assert m["reverse_s"] == pytest.approx(0.2)


def test_segment_membership_uses_the_worksheets_change_distance():
    # A right angle at (10, 0): x = 1.02 m, so the sample at x = 8.98 belongs to segment 1.
    pts = [(8.97, 0.0, 0.0), (8.98, 0.0, 0.0), (8.99, 0.0, 0.0)]
    sc = score(_traj(pts), [(0, 0), (10, 0), (10, 10)], 300)
    assert sc.segment == [0, 1, 1]
