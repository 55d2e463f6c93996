"""The dashboard's plain state: map frame choice, trail, cross-track history, page messages."""

from __future__ import annotations

import itertools
import json
import math

import pytest

from altar.dashboard.link import Backoff, explain_refusal
from altar.dashboard.telemetry import Telemetry, TelemetryParams
from altar.geo import LocalFrame
from altar.protocol import (
    AimStatus,
    BatteryStatus,
    DiagnosticsStatus,
    DifferentialStatus,
    GuidanceFlag,
    GuidanceStatus,
    PoseStatus,
)
from altar.protocol.codes import NO_SEGMENT

LAT0, LON0 = 57.0147, 9.9860
FRAME = LocalFrame.at(LAT0, LON0)


def pose_at(x: float, y: float, heading_deg: float = 0.0, mode: int = 3) -> PoseStatus:
    lat, lon = FRAME.to_latlon(x, y)
    return PoseStatus(lat, lon, heading_deg, 1.0, mode, 12)


def guidance(
    xte: float, *, mode: int = 1, active: bool = True, holds: bool = False
) -> GuidanceStatus:
    flags = GuidanceFlag.HEADING_CALIBRATED | GuidanceFlag.RTK_FIXED
    if active:
        flags |= GuidanceFlag.ROUTE_ACTIVE
    if holds:
        flags |= GuidanceFlag.HOLDS_CONTROL
    return GuidanceStatus(mode, flags, 0 if active else NO_SEGMENT, xte, 7.5)


def test_frame_from_the_configured_origin_is_kept() -> None:
    t = Telemetry(origin=(LAT0, LON0))
    t.set_route([FRAME.to_latlon(100.0, 50.0)])
    t.apply(pose_at(30.0, -20.0), 0.0)
    assert t.frame is not None
    assert (t.frame.origin_lat_deg, t.frame.origin_lon_deg) == (LAT0, LON0)
    x, y = t.local(*FRAME.to_latlon(30.0, -20.0)) or (math.nan, math.nan)
    assert x == pytest.approx(30.0, abs=1e-6) and y == pytest.approx(-20.0, abs=1e-6)


def test_frame_from_the_first_waypoint_before_any_pose() -> None:
    t = Telemetry()
    wp = FRAME.to_latlon(12.0, 5.0)
    t.set_route([wp, FRAME.to_latlon(20.0, 5.0)])
    t.apply(pose_at(0.0, 0.0), 0.0)
    assert t.frame is not None and (t.frame.origin_lat_deg, t.frame.origin_lon_deg) == wp
    # The vehicle stands 12 m west and 5 m south of the map origin.
    msg = t.live_message(0.0)
    assert msg["pose"]["x"] == pytest.approx(-12.0, abs=1e-3)
    assert msg["pose"]["y"] == pytest.approx(-5.0, abs=1e-3)


def test_frame_from_the_first_pose_then_fixed() -> None:
    t = Telemetry()
    assert t.frame is None
    with pytest.raises(ValueError, match="no frame"):
        t.latlon(1.0, 1.0)
    t.apply(pose_at(3.0, 4.0), 0.0)
    assert t.frame is not None
    first = (t.frame.origin_lat_deg, t.frame.origin_lon_deg)
    t.apply(pose_at(50.0, 50.0), 1.0)
    t.set_route([FRAME.to_latlon(-40.0, 0.0)])
    assert (t.frame.origin_lat_deg, t.frame.origin_lon_deg) == first
    lat, lon = t.latlon(0.0, 0.0)
    assert (lat, lon) == pytest.approx(FRAME.to_latlon(3.0, 4.0), abs=1e-9)


def test_route_message_in_local_metres_and_change_detection() -> None:
    t = Telemetry(origin=(LAT0, LON0))
    pts = [FRAME.to_latlon(0.0, 5.0), FRAME.to_latlon(10.0, 5.0)]
    assert t.set_route(pts) is True
    assert t.set_route(list(pts)) is False
    route = t.route_message()["points"]
    assert [(p["x"], p["y"]) for p in route] == [
        pytest.approx((0.0, 5.0), abs=1e-3),
        pytest.approx((10.0, 5.0), abs=1e-3),
    ]
    assert route[1]["lat"] == pts[1][0] and route[1]["lon"] == pts[1][1]
    assert t.set_route([]) is True and t.route_message()["points"] == []


def test_trail_keeps_points_at_least_a_step_apart_and_is_bounded() -> None:
    t = Telemetry(origin=(LAT0, LON0), params=TelemetryParams(trail_step_m=0.1, trail_max_points=5))
    for i in range(8):  # every 0.06 m: every other pose is 0.12 m from the last trail point
        t.apply(pose_at(0.06 * i, 0.0), float(i))
    xs = [x for x, _ in t.trail]
    assert xs == pytest.approx([0.0, 0.12, 0.24, 0.36], abs=1e-3)
    for i in range(8, 40):
        t.apply(pose_at(0.06 * i, 0.0), float(i))
    assert len(t.trail) == 5
    assert t.trail[-1][0] == pytest.approx(0.06 * 38, abs=1e-3)


def test_xte_history_samples_at_its_step_and_keeps_the_last_minute() -> None:
    t = Telemetry(origin=(LAT0, LON0), params=TelemetryParams(xte_window_s=60.0, xte_step_s=0.1))
    # 100 statuses per second for 70 s (a robot run 10x faster than the wall).
    for k in range(7000):
        t.apply(guidance(0.01 * (k % 50)), 1000.0 + k * 0.01)
    ts = [s[0] for s in t.xte]
    assert 1069.99 - 0.1 - 1e-6 <= ts[-1] <= 1069.99 + 1e-6  # the newest sample is < 1 step old
    assert ts[0] >= ts[-1] - 60.0
    assert len(ts) == pytest.approx(600, abs=2)
    assert min(b - a for a, b in itertools.pairwise(ts)) >= 0.09 - 1e-9
    # Off the route the plot gets a gap (None), not a zero.
    t.apply(guidance(0.3, mode=2, active=False), 1071.0)
    assert t.xte[-1] == (1071.0, None)
    tail = t.live_message(1071.0)["xte_tail"]
    assert len(tail) == 10 and tail[-1] == [1071.0, None]


def test_live_message_panels_and_aim_only_while_fresh_in_auto() -> None:
    t = Telemetry(origin=(LAT0, LON0))
    t.apply(pose_at(1.0, 2.0, heading_deg=90.0, mode=2), 10.0)
    t.apply(guidance(-0.25, holds=True), 10.0)
    t.apply(BatteryStatus(3, 8), 10.0)
    t.apply(DifferentialStatus(0.5, -0.25), 10.0)
    t.apply(AimStatus(*FRAME.to_latlon(2.0, 3.0)), 10.0)
    m = t.live_message(10.2)
    assert m["pose"]["heading_rad"] == pytest.approx(0.0, abs=1e-4)  # east
    assert m["pose"]["position_mode_name"] == "RTK float"
    assert m["pose"]["age_s"] == pytest.approx(0.2)
    g = m["guidance"]
    assert (g["mode_name"], g["segment"], g["xte_m"], g["distance_m"]) == ("auto", 0, -0.25, 7.5)
    assert g["holds_control"] and g["calibrated"] and g["rtk_fixed"] and not g["safety_stop"]
    assert m["battery"] == {"state": 3, "state_name": "critical", "percent": 8}
    assert m["differential"] == {"v_mps": 0.5, "w_radps": -0.25}
    assert m["aim"] == pytest.approx({"x": 2.0, "y": 3.0}, abs=1e-3)
    assert "aim" not in t.live_message(11.0)  # no aim status for 1 s: gone
    t.apply(AimStatus(*FRAME.to_latlon(2.0, 3.0)), 12.0)
    t.apply(guidance(0.0, mode=2, active=False), 12.0)
    manual = t.live_message(12.0)
    assert "aim" not in manual and manual["guidance"]["xte_m"] is None
    json.dumps(manual, allow_nan=False)


def test_no_fix_and_non_finite_values_make_valid_json() -> None:
    t = Telemetry(origin=(LAT0, LON0))
    lat, lon = FRAME.to_latlon(0.0, 0.0)
    t.apply(PoseStatus(lat, lon, 0.0, math.nan, 255, 0), 0.0)
    t.apply(GuidanceStatus(1, GuidanceFlag.ROUTE_ACTIVE, 0, math.inf, math.nan), 0.0)
    m = t.live_message(0.0)
    assert m["pose"]["position_mode_name"] == "no fix" and m["pose"]["speed_mps"] is None
    assert m["guidance"]["xte_m"] is None and m["guidance"]["distance_m"] is None
    json.dumps(m, allow_nan=False)


def test_diagnostics_panel_from_status_0x15() -> None:
    t = Telemetry(origin=(LAT0, LON0))
    assert "diagnostics" not in t.live_message(0.0)
    # Before the chain settles: latency and clock unknown (NaN → null), the configured lever arm.
    nan = math.nan
    t.apply(DiagnosticsStatus(nan, nan, nan, -0.5, 0.25, 1.0, 1.0, 0, 0), 1.0)
    d = t.live_message(1.0)["diagnostics"]
    assert d["gps_latency_s"] is None and d["clock_offset_s"] is None
    assert d["correction_age_s"] is None and not d["clock_settled"]
    assert (d["antenna_x_m"], d["antenna_y_m"], d["lever_arm_learnt"]) == (-0.5, 0.25, False)
    assert (d["suspect"], d["suspect_name"], d["configuration_suspect"]) == (0, "none", False)
    json.dumps(t.live_message(1.0), allow_nan=False)
    # Settled, lever arm learnt, antenna suspect (flags bit0 | bit3 | bit4).
    t.apply(DiagnosticsStatus(0.05, 3600.3, nan, -0.48, 0.27, 0.75, 1.02, 0x19, 1), 2.0)
    d = t.live_message(2.0)["diagnostics"]
    assert d["gps_latency_s"] == pytest.approx(0.05) and d["clock_offset_s"] == 3600.3
    assert d["clock_settled"] and d["lever_arm_learnt"] and d["configuration_suspect"]
    assert (d["antenna_x_m"], d["antenna_y_m"]) == (-0.48, 0.27)
    assert (d["yaw_rate_scale"], d["speed_scale"]) == (0.75, 1.02)
    assert (d["suspect"], d["suspect_name"]) == (1, "antenna position")
    assert not d["recording"] and not d["corrections_flowing"]


def test_params_are_validated() -> None:
    with pytest.raises(ValueError, match="xte_step_s"):
        TelemetryParams(xte_step_s=0.0)
    with pytest.raises(ValueError, match="trail_max_points"):
        TelemetryParams(trail_max_points=1)
    with pytest.raises(ValueError, match="max_s"):
        Backoff(initial_s=2.0, max_s=1.0)


def test_backoff_doubles_up_to_its_cap() -> None:
    b = Backoff(initial_s=0.25, factor=2.0, max_s=5.0)
    assert [b.delay_s(n) for n in range(1, 9)] == [0.25, 0.5, 1.0, 2.0, 4.0, 5.0, 5.0, 5.0]


def test_refusals_are_explained_from_the_guidance_flags() -> None:
    cal, rtk = GuidanceFlag.HEADING_CALIBRATED, GuidanceFlag.RTK_FIXED
    held, stop = GuidanceFlag.HOLDS_CONTROL, GuidanceFlag.SAFETY_STOP

    def g(flags: int) -> GuidanceStatus:
        return GuidanceStatus(2, flags, NO_SEGMENT, 0.0, 0.0)

    assert explain_refusal("add_waypoint", 0x05, g(cal | rtk)) == (
        "refused now: another MCC may hold control"
    )
    assert explain_refusal("drive", 0x05, g(cal | rtk | held | stop)) == (
        "refused now: a safety stop is active (clear it by setting a mode)"
    )
    auto = explain_refusal("set_mode:auto", 0x05, g(rtk | held))
    assert auto == "refused now: no valid heading calibration (run calibrate first)"
    auto = explain_refusal("set_mode:auto", 0x05, g(cal))
    assert "not RTK fixed" in auto and "another MCC may hold control" in auto
    assert "heading calibration" not in auto
    assert "may hold control" in explain_refusal("clear_waypoints", 0x05, None)
    assert "fence" in explain_refusal("add_waypoint", 0x03, None)
    assert "full" in explain_refusal("add_waypoint_here", 0x06, None)
    assert "0x2A" in explain_refusal("drive", 0x2A, None)
