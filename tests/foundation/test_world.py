"""The world model: each disturbance of simulation.md does what the contract says."""

from __future__ import annotations

import math
import statistics

import pytest

from altar.geo import compass_deg_to_heading_rad, heading_rad_to_compass_deg
from altar.sim.scenario import parse_scenario
from altar.sim.world import World


def _world(sensors=None, vehicle=None, **top):
    data = {"waypoints": [[0, 0], [100, 0]], "seed": 3, **top}
    if sensors:
        data["sensors"] = sensors
    if vehicle:
        data["vehicle"] = vehicle
    return World(parse_scenario(data))


def _drive(w, seconds, v=1.0, omega=0.0):
    w.set_command(v, omega)
    gps, mag = [], []
    while w.t < seconds - 1e-9:
        w.step()
        gps += w.pop_gps()
        mag += w.pop_compass()
    return gps, mag


def test_ideal_sensors_at_20hz():
    w = _world()
    gps, mag = _drive(w, 2.0)
    assert len(gps) == 41 and len(mag) == 41  # t = 0 … 2.0 s inclusive
    f = gps[-1]
    assert f.position_mode == 3 and f.satellites > 4
    assert f.t_arrival_s == f.t_fix_s
    assert mag[-1].heading_deg == pytest.approx(90.0)


def test_gps_noise_includes_one_ppm_of_the_base_distance():
    w = _world({"gps_noise_m": 0.01, "rtk_base_m": 10_000.0})
    gps, _ = _drive(w, 60.0, v=0.0)
    sd = statistics.pstdev([f.x_m for f in gps])
    assert sd == pytest.approx(0.02, rel=0.1)  # 1 cm + 1 ppm × 10 km
    assert statistics.pstdev([f.y_m for f in gps]) == pytest.approx(0.02, rel=0.1)


def test_lever_arm_places_the_antenna():
    w = _world({"gps_antenna_m": [-0.5, 0.3]}, start={"x": 0, "y": 0, "heading_deg": 90})
    f = w.pop_gps()[0]
    # Facing north: forward −0.5 is south, left +0.3 is west.
    assert (f.x_m, f.y_m) == pytest.approx((-0.3, -0.5))
    w = _world({"gps_antenna_m": [0.0, 0.5]})
    gps, _ = _drive(w, 1.0, v=0.0, omega=1.0)  # turning on the spot, facing about east
    # The antenna 0.5 m left of the centre swings backwards when turning left.
    last = gps[-1]
    h = w.state.heading_rad
    assert last.speed_mps == pytest.approx(0.5, abs=0.01)
    course = compass_deg_to_heading_rad(last.course_deg)
    assert math.cos(course - (h + math.pi)) == pytest.approx(1.0, abs=0.01)


def test_latency_delays_arrival_and_keeps_the_true_fix_time():
    w = _world({"gps_latency_s": 0.1})
    assert w.pop_gps() == []
    gps, _ = _drive(w, 1.0)
    assert all(f.t_arrival_s == pytest.approx(f.t_fix_s + 0.1) for f in gps)
    # The fix describes where the vehicle WAS at t_fix (1 m/s from rest).
    last = gps[-1]
    assert last.t_fix_s == pytest.approx(0.9)
    assert w.state.x_m - last.x_m == pytest.approx(0.1, abs=0.01)


def test_outages_and_rtk_float():
    w = _world(
        {
            "gps_outages": [[1.0, 1.5]],
            "rtk_float": [[2.0, 3.0]],
            "gps_noise_m": 0.001,
            "mag_outages": [[0.5, 0.8]],
        }
    )
    gps, mag = _drive(w, 4.0)
    assert not [f for f in gps if 1.0 <= f.t_arrival_s <= 1.5]
    assert len([f for f in gps if 1.5 < f.t_arrival_s < 2.0]) == 9
    assert {f.position_mode for f in gps if 2.0 <= f.t_fix_s <= 3.0} == {2}
    assert {f.position_mode for f in gps if f.t_fix_s > 3.0} == {3}
    assert not [m for m in mag if 0.5 <= m.t_s <= 0.8]


def test_degauss_profile_is_a_half_sine_from_half_a_period():
    w = _world({"degauss": {"period_s": 3.0, "duration_s": 0.2, "amplitude_deg": 12.0}})
    _, mag = _drive(w, 10.0, v=0.0)
    dev = {round(m.t_s, 2): m.degauss_deg for m in mag}
    assert dev[1.45] == 0.0 and dev[1.5] == 0.0
    assert abs(dev[1.6]) == pytest.approx(12.0)  # peak at τ = duration/2
    assert abs(dev[1.55]) == pytest.approx(12.0 * math.sin(math.pi / 4))
    assert dev[1.75] == 0.0 and abs(dev[4.6]) == pytest.approx(12.0)
    peaks = [dev[t] for t in (1.6, 4.6, 7.6)]
    for m in mag:
        assert m.heading_deg == pytest.approx((90.0 + m.degauss_deg) % 360.0)
    # Signs come from the seeded generator: deterministic per seed.
    w2 = _world({"degauss": {"period_s": 3.0, "duration_s": 0.2, "amplitude_deg": 12.0}})
    _, mag2 = _drive(w2, 10.0, v=0.0)
    assert [m.degauss_deg for m in mag2] == [m.degauss_deg for m in mag]
    assert all(abs(p) == pytest.approx(12.0) for p in peaks)


def test_compass_bias_noise_and_mount():
    w = _world({"mag_bias_deg": 2.0, "mag_noise_deg": 0.5, "mag_mount_deg": 7.0})
    _, mag = _drive(w, 30.0, v=0.0)
    errs = [m.heading_deg - 90.0 for m in mag]
    assert statistics.mean(errs) == pytest.approx(2.0, abs=0.05)  # sim ignores the mount
    assert statistics.pstdev(errs) == pytest.approx(0.5, rel=0.1)
    robot = World(
        parse_scenario({"waypoints": [[0, 0], [1, 0]], "sensors": {"mag_mount_deg": 7.0}}),
        apply_mount=True,
    )
    assert robot.pop_compass()[0].heading_deg == pytest.approx(97.0)


def test_odometry_in_base_units_with_noise_and_slip_overstating_yaw():
    w = _world({"odo_noise_mps": 0.0}, {"yaw_slip": 0.3})
    _drive(w, 3.0, v=1.3, omega=1.0)
    odo = w.odometry()
    assert (odo.v_left_base_mps + odo.v_right_base_mps) / 2 == pytest.approx(1.0)  # 1.3 / 1.3
    odo_yaw = (odo.v_right_base_mps - odo.v_left_base_mps) * 1.3 / (2 * 0.34)
    _v, w_true = w.true_speeds()
    assert odo_yaw == pytest.approx(1.0) and w_true == pytest.approx(0.7)
    n = _world({"odo_noise_mps": 0.05})
    samples = [n.odometry().v_left_base_mps for _ in range(2000)]
    assert statistics.pstdev(samples) == pytest.approx(0.05, rel=0.1)


def test_same_seed_same_world_other_seed_other_noise():
    s = {"gps_noise_m": 0.02, "mag_noise_deg": 1.0}
    a, b, c = _world(s), _world(s), _world(s, seed=4)
    ga, _ = _drive(a, 1.0)
    gb, _ = _drive(b, 1.0)
    gc, _ = _drive(c, 1.0)
    assert [f.x_m for f in ga] == [f.x_m for f in gb]
    assert [f.x_m for f in ga] != [f.x_m for f in gc]


def test_geodetic_fix_and_heading_conventions():
    w = _world(origin={"lat": 57.0147, "lon": 9.986})
    f = w.pop_gps()[0]
    assert f.lat_deg == pytest.approx(57.0147, abs=1e-9) and f.lon_deg == pytest.approx(9.986)
    assert heading_rad_to_compass_deg(compass_deg_to_heading_rad(33.0)) == pytest.approx(33.0)


def test_truth_v2_drift_creeps_while_moving_and_holds_at_rest():
    sc = parse_scenario(
        {"waypoints": [[0, 0], [10, 0]], "vehicle": {"drift_mps": [0.0, 0.02]}, "seed": 1}
    )
    w = World(sc)
    w.advance(2.0)
    assert abs(w.state.y_m) < 1e-9  # at rest: held by static friction
    w.set_command(1.0, 0.0)
    w.advance(4.0)
    assert 0.02 * 1.5 < w.state.y_m < 0.02 * 2.0  # moving: the slope's creep, unseen by odometry
    assert abs(w.odometry().v_left_base_mps - w.odometry().v_right_base_mps) < 1e-9


def test_truth_v2_slip_patches_jitter_and_clock():
    sc = parse_scenario(
        {
            "waypoints": [[0, 0], [10, 0]],
            "vehicle": {"yaw_slip_patches": [{"x": [2.0, 5.0], "y": [-1.0, 1.0], "yaw_slip": 0.5}]},
            "sensors": {
                "gps_latency_s": 0.05,
                "gps_latency_jitter_s": 0.04,
                "gps_clock_offset_s": 3600.3,
                "gps_clock_steps": [[3605.0, 0.8]],
            },
        }
    )
    assert sc.vehicle.yaw_slip_at(3.0, 0.0) == 0.5 and sc.vehicle.yaw_slip_at(6.0, 0.0) == 0.0
    w = World(sc)
    w.advance(10.0)
    fixes = w.pop_gps()
    arrivals = [f.t_arrival_s for f in fixes]
    assert arrivals == sorted(arrivals)  # a serial line is FIFO
    lags = [f.t_arrival_s - f.t_fix_s for f in fixes]
    assert min(lags) >= 0.05 - 1e-9 and max(lags) <= 0.05 + 0.04 + 1e-9
    assert w.robot_time(1.0) == 3601.3
    assert abs(w.robot_time(6.0) - (3606.3 + 0.8)) < 1e-9  # stepped at robot time 3605
