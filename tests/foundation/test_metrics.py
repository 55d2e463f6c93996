"""Metrics on hand-made trajectories: membership, acquisition, overshoot, reversals."""

from __future__ import annotations

import itertools
import math

import pytest

from altar.sim.metrics import log_safety_stop, score
from altar.sim.scenario import DEFAULT_ORIGIN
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


# Version 2 metrics (simulation.md, "New metrics"): hand-built trajectories, exact numbers.


def _rows(points, dt=0.01, v=1.0, mode=1, segment=0):
    """Rows (t, x, y, heading) moving at v, then the standstill the contract ends a run with."""
    tr = Trajectory()
    for i, (x, y, h) in enumerate(points):
        tr.append(i * dt, x, y, h, v, 0.0, v, v, segment, mode)
    return tr


def _stand(tr, n=60, dt=0.01, mode=1, segment=-1):
    t0, x, y, h = tr.t[-1], tr.x[-1], tr.y[-1], tr.heading[-1]
    for k in range(1, n + 1):
        tr.append(t0 + k * dt, x, y, h, 0.0, 0.0, 0.0, 0.0, segment, mode)
    return tr


def _join_from_3m_off():
    # From (0, 3) straight at the line y = 0 at 45°, on it at (3, 0), then along it to (20, 0);
    # a 45 mm bump at s = 4.99 (1.99 m past acquisition: not settled), 30 mm at s = 5.0 (settled)
    # and −20 mm at s = 10.
    pts = [(0.25 * k, 3.0 - 0.25 * k, -math.pi / 4) for k in range(12)]
    bumps = {4.99: 0.045, 5.0: 0.03, 10.0: -0.02}
    xs = [3.0 + 0.25 * k for k in range(69)] + [4.99]
    for x in sorted(xs):
        pts.append((x, bumps.get(x, 0.0), 0.0))
    return _stand(_rows(pts))


def test_join_from_3m_off_acquires_3m_along_and_settles_2m_later():
    m = score(_join_from_3m_off(), [(0, 0), (20, 0)], 300).metrics
    seg = m["segments"][0]
    assert seg["acquired"] and seg["acquire_m"] == 3.0 and m["acquire_m"] == 3.0
    # The join (3 m out) is not scored; the bump 1.99 m past acquisition is scored, not settled.
    assert m["max_xte_m"] == 0.045 and seg["max_xte_m"] == 0.045
    assert m["settled_max_xte_m"] == 0.03 and seg["settled_max_xte_m"] == 0.03
    settled = 61 + 60  # s = 5.0, 5.25, …, 20.0, and the 60 standstill samples at the end
    rms = math.sqrt((0.03**2 + 0.02**2) / settled)
    assert m["settled_rms_xte_m"] == pytest.approx(rms, rel=1e-12)
    assert seg["settled_rms_xte_m"] == m["settled_rms_xte_m"]
    scored = 70 + 60  # s = 3.0 … 20.0 every 0.25 m, 4.99, and the standstill
    assert m["rms_xte_m"] == pytest.approx(
        math.sqrt((0.045**2 + 0.03**2 + 0.02**2) / scored), rel=1e-12
    )
    assert m["reached"] and m["safety_stop"] is False and m["duration_limited"] is False


def test_the_settled_margin_is_two_metres_past_acquisition():
    # Acquired at s = 1.0 on the line; a 40 mm error at s = 2.999 and 35 mm at s = 3.0.
    pts = [(0.0, 0.5, 0.0), (1.0, 0.0, 0.0), (2.999, 0.04, 0.0), (3.0, 0.035, 0.0)]
    pts += [(4.0, 0.0, 0.0), (10.0, 0.0, 0.0)]
    m = score(_stand(_rows(pts)), [(0, 0), (10, 0)], 300).metrics
    assert m["acquire_m"] == 1.0
    assert m["max_xte_m"] == 0.04 and m["settled_max_xte_m"] == 0.035


def test_acquire_is_floored_at_zero_and_measured_from_the_first_sample_in_the_segment():
    # Starts 2 m before the first waypoint, on the line: acquired at once, s = −2 − (−2) = 0.
    pts = [(-2.0 + 0.5 * k, 0.0, 0.0) for k in range(25)]
    m = score(_stand(_rows(pts)), [(0, 0), (10, 0)], 300).metrics
    assert m["acquire_m"] == 0.0 and m["segments"][0]["acquire_m"] == 0.0
    # Moving backwards along the line before acquiring (standing, v = 0): floored at 0.
    tr = Trajectory()
    tr.append(0.0, 1.0, 0.2, 0.0, 0.0, 0.0, 0.0, 0.0, 0, 1)
    tr.append(0.01, 0.5, 0.0, 0.0, 1.0, 0.0, 1.0, 1.0, 0, 1)
    tr.append(0.02, 3.0, 0.0, 0.0, 1.0, 0.0, 1.0, 1.0, 0, 1)
    assert score(tr, [(0, 0), (10, 0)], 300).metrics["acquire_m"] == 0.0


def _corner(second_leg_x):
    # Along segment 0 to x = 9 (inside the 1.02 m change distance of the right angle at (10, 0):
    # segment 1 from there, s = 0, 1 m left of it), then to the line x = second_leg_x and north.
    pts = [(0.25 * k, 0.0, 0.0) for k in range(37)]
    pts += [(9.0 + 0.25 * k * (second_leg_x - 9.0), 0.25 * k, math.pi / 4) for k in range(1, 5)]
    pts += [(second_leg_x, 1.0 + 0.25 * k, math.pi / 2) for k in range(1, 37)]
    return _stand(_rows(pts))


def test_top_level_acquire_is_the_largest_over_segments():
    sc = score(_corner(10.0), [(0, 0), (10, 0), (10, 10)], 300)
    m = sc.metrics
    assert [s["acquire_m"] for s in m["segments"]] == [0.0, 1.0]
    assert m["acquire_m"] == 1.0
    assert m["settled_max_xte_m"] == 0.0 and m["settled_rms_xte_m"] == 0.0


def test_a_segment_never_acquired_has_null_join_and_settled_figures():
    m = score(_corner(10.25), [(0, 0), (10, 0), (10, 10)], 300).metrics
    first, second = m["segments"]
    assert first["acquired"] and first["acquire_m"] == 0.0 and first["settled_max_xte_m"] == 0.0
    assert second["acquired"] is False
    assert second["acquire_m"] is None
    assert second["settled_max_xte_m"] is None and second["settled_rms_xte_m"] is None
    # The run fails as a whole: the top-level join and settled figures are null, not segment 0's.
    assert m["acquire_m"] is None
    assert m["settled_max_xte_m"] is None and m["settled_rms_xte_m"] is None
    assert m["max_xte_m"] == 1.0  # version 1: the unacquired segment counts with all its samples


def test_a_short_acquired_segment_without_settled_samples_pools_the_others():
    # Segment 1 is 1.5 m long: acquired, but never 2 m past acquisition.
    pts = [(0.25 * k, 0.0, 0.0) for k in range(40)] + [
        (10.0, 0.25 * k, math.pi / 2) for k in range(7)
    ]
    m = score(_stand(_rows(pts)), [(0, 0), (10, 0), (10, 1.5)], 300).metrics
    assert m["segments"][1]["acquired"] and m["segments"][1]["settled_max_xte_m"] is None
    assert m["settled_max_xte_m"] == 0.0


def test_start_segment_scores_from_that_segment_on():
    # A resume on the last segment of a U: the vehicle drives west along y = 10 from x = 8.
    route = [(0, 0), (10, 0), (10, 10), (0, 10)]
    tr = _stand(_rows([(8.0 - 0.25 * k, 10.0, math.pi) for k in range(33)]))
    m = score(tr, route, 300, start_segment=2).metrics
    assert [s["segment"] for s in m["segments"]] == [2]
    assert m["acquire_m"] == 0.0 and m["settled_max_xte_m"] == 0.0 and m["reached"]
    # Without it the first sample is in segment 0, which it never leaves (x < 8.98).
    m0 = score(tr, route, 300).metrics
    assert m0["segments"][0]["acquired"] is False and not m0["reached"]


def test_safety_stop_from_the_log_mode_column():
    line = [(0.25 * k, 0.0, 0.0) for k in range(10)]
    # Auto, then mode 2 while the controller still follows segment 0: a failsafe stop.
    stopped = _stand(_rows(line), mode=2, segment=0)
    assert log_safety_stop(stopped)
    m = score(stopped, [(0, 0), (10, 0)], 300).metrics
    assert m["safety_stop"] is True and m["reached"] is False and m["duration_limited"] is False
    # Finished (segment −1), then the operator switches to manual: not a safety stop.
    done = _stand(_rows([*line, (10.0, 0.0, 0.0)]), mode=1, segment=-1)
    _stand(done, n=10, mode=2, segment=-1)
    assert not log_safety_stop(done)
    assert score(done, [(0, 0), (10, 0)], 300).metrics["safety_stop"] is False
    # altar sim knows its stop reason: the keyword wins over the log.
    assert score(stopped, [(0, 0), (10, 0)], 300, safety_stop=False).metrics["safety_stop"] is False


def test_duration_limited_when_the_limit_ends_the_run():
    moving = _rows([(0.01 * k, 0.0, 0.0) for k in range(501)])  # t = 0 … 5 s, still moving
    m = score(moving, [(0, 0), (100, 0)], 5.0).metrics
    assert m["duration_limited"] is True and m["reached"] is False
    assert score(moving, [(0, 0), (100, 0)], 10.0).metrics["duration_limited"] is False
    # Standing still but not finished when the limit comes: the limit ended it too.
    stuck = _stand(_rows([(0.01 * k, 0.0, 0.0) for k in range(101)]), n=400, segment=0)
    assert score(stuck, [(0, 0), (100, 0)], stuck.t[-1]).metrics["duration_limited"] is True
    # Finished and stood still exactly at the limit: the run ended by itself.
    done = _stand(_rows([(0.25 * k, 0.0, 0.0) for k in range(41)]))
    assert score(done, [(0, 0), (10, 0)], done.t[-1]).metrics["duration_limited"] is False


def test_origin_is_always_present():
    tr = _stand(_rows([(0.25 * k, 0.0, 0.0) for k in range(41)]))
    m = score(tr, [(0, 0), (10, 0)], 300, origin=(55.5, 12.25)).metrics
    assert m["origin"] == {"lat": 55.5, "lon": 12.25}
    assert score(tr, [(0, 0), (10, 0)], 300).metrics["origin"] == {
        "lat": DEFAULT_ORIGIN[0],
        "lon": DEFAULT_ORIGIN[1],
    }
    empty = score(Trajectory(), [(0, 0), (10, 0)], 300, origin=(1.0, 2.0)).metrics
    assert empty["origin"] == {"lat": 1.0, "lon": 2.0} and empty["acquire_m"] is None


def _polyline(wps, step=0.05):
    """Exactly along the waypoints, heading along each leg, then standing at the end."""
    pts = []
    for (ax, ay), (bx, by) in itertools.pairwise(wps):
        n = max(1, round(math.hypot(bx - ax, by - ay) / step))
        h = math.atan2(by - ay, bx - ax)
        pts += [(ax + (bx - ax) * k / n, ay + (by - ay) * k / n, h) for k in range(n)]
    pts.append((*wps[-1], pts[-1][2]))
    return _stand(_rows(pts))


def test_a_short_leg_after_a_hairpin_is_not_passed_over_from_the_row_before():
    # A 169° hairpin after a 30 m row: its change distance is 10.3 m, and from there the 6.1 m
    # leg after it is already behind the vehicle (its projection is past the leg's end). Read
    # literally the rule would hand the vehicle on to the last leg 10 m before the hairpin and
    # score the row against a line it crosses; a segment the vehicle heads against is not
    # handed over, so each leg is scored where it is driven.
    wps = [(0.0, 0.0), (30.0, 0.0), (24.0, 1.2), (24.0, 10.0)]
    sc = score(_polyline(wps), wps, 300)
    m = sc.metrics
    assert [s["acquired"] for s in m["segments"]] == [True, True, True]
    assert m["segments"][1]["max_xte_m"] == pytest.approx(0.0, abs=1e-9)
    assert m["max_xte_m"] <= 0.055  # the last leg acquired inside the band as the corner nears
    # Still on the row 10 m before the hairpin, the samples are the short leg's (not scored,
    # heading against it), never the last leg's.
    i = next(k for k, p in enumerate(sc.segment) if p == 1)
    assert 19.0 < _polyline(wps).x[i] < 20.0
    assert all(p != 2 for p, x in zip(sc.segment, _polyline(wps).x, strict=True) if x > 25.0)


def test_a_leg_turned_onto_already_within_its_change_distance_is_skipped():
    # A 6 m leg between two 153° turns (change distance 3.0 m, half the leg). Turned onto at
    # its corner it is scored; a vehicle that turns onto it only 3.8 m along it is already
    # within its change distance, so it is handed over in that sample: skipped, no failure.
    wps = [(0.0, 0.0), (20.0, 0.0), (14.65, 2.72), (34.65, 2.72)]
    m = score(_polyline(wps), wps, 300).metrics
    assert [s["acquired"] for s in m["segments"]] == [True, True, True]
    pts = [(0.25 * k, 0.0, 0.0) for k in range(65)]  # along the first leg to x = 16
    pts += [(16.0, 0.5 + 0.1 * k, math.pi / 2) for k in range(23)]  # north, onto the last leg
    pts += [(16.0 + 0.5 * k, 2.72, 0.0) for k in range(38)]
    m = score(_stand(_rows(pts)), wps, 300).metrics
    segs = m["segments"]
    assert segs[1].get("skipped") is True and segs[1]["acquired"] is None
    assert segs[0]["acquired"] and segs[2]["acquired"] and m["reached"]


def test_a_spike_back_in_the_route_driven_past_does_not_hold_the_vehicle():
    # A 0.2 m leg back at x = 30 and on: a vehicle driving straight through is handed on past
    # the spike (it never turns onto it), not held in it for the rest of the run.
    wps = [(0.0, 0.0), (30.0, 0.0), (29.8, 0.05), (60.0, 0.05)]
    pts = [(0.25 * k, 0.0 + 0.05 * (k >= 120), 0.0) for k in range(241)]
    m = score(_stand(_rows(pts)), wps, 300).metrics
    assert m["reached"]
    assert [s["acquired"] for s in m["segments"]] == [True, None, True]


def test_the_row_before_a_hairpin_is_held_in_the_short_leg_heading_against_it():
    # Driving east on the row within its change distance: in the short leg (segment 1), not
    # scored there until the vehicle has turned onto it.
    wps = [(0.0, 0.0), (20.0, 0.0), (14.65, 2.72), (34.65, 2.72)]
    tr = _polyline(wps)
    sc = score(tr, wps, 300)
    east = [k for k in range(len(tr)) if 16.0 < tr.x[k] < 20.0 and tr.y[k] == 0.0]
    assert east and all(sc.segment[k] == 1 and not sc.scored[k] for k in east)
