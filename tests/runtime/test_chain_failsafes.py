"""The failsafe policy of the onboard chain, on a virtual clock (each test fails without it)."""

from __future__ import annotations

import math

import pytest

from altar.control.chain import MODE_AUTO, MODE_MANUAL, ChainParams, OnboardChain
from altar.control.failsafe import FailsafeParams, StopReason
from altar.estimation.measurements import (
    HeadingMeasurement,
    OdometryMeasurement,
    PositionMeasurement,
)
from altar.estimation.passthrough import PassthroughEstimator
from altar.guidance.helmsman import Helmsman
from altar.planning.route import Route

DT = 0.05


def _chain(**failsafe):
    route = Route()
    route.add(0, 0)
    route.add(100, 0)
    chain = OnboardChain(
        Helmsman(), PassthroughEstimator(), route, ChainParams(failsafe=FailsafeParams(**failsafe))
    )
    chain.set_mode(MODE_AUTO)
    return chain


def _feed(chain, t, *, gps=True, heading=True, odometry=True, mode=3, x=None):
    if gps:
        chain.on_position(PositionMeasurement(t, x if x is not None else t, 0.0, 1.0, 0.0, mode), t)
    if heading:
        chain.on_heading(HeadingMeasurement(t, 0.0), t)
    if odometry:
        chain.on_odometry(OdometryMeasurement(t, 1.0, 1.0), t)


def _run(chain, t0, t1, **kw):
    outs = []
    t = t0
    while t < t1 - 1e-9:
        _feed(chain, t, **kw)
        outs.append(chain.step(t))
        t += DT
    return outs, t


def test_healthy_chain_drives():
    chain = _chain()
    outs, _ = _run(chain, 0.0, 1.0)
    assert outs[-1].v_mps > 1.0 and not any(o.alerts for o in outs)


def test_gps_lost_beyond_the_bridge_stops_with_0x03_then_0x08():
    chain = _chain()
    _, t = _run(chain, 0.0, 1.0)
    outs, t = _run(chain, t, t + 1.9, gps=False)
    assert all(o.stop_reason is None for o in outs)  # within the 2 s bridge limit
    assert outs[-1].v_mps > 0
    outs, _ = _run(chain, t, t + 0.3, gps=False)
    stop = next(o for o in outs if o.stop_reason is not None)
    assert stop.stop_reason == StopReason.GPS_LOST
    assert stop.alerts == (StopReason.GPS_LOST, StopReason.SAFETY_STOP)
    assert stop.v_mps == 0.0 and stop.omega_radps == 0.0  # zero within the same cycle
    assert chain.mode == MODE_MANUAL and chain.safety_stop == StopReason.GPS_LOST


def test_heading_silent_for_half_a_second_stops_with_0x05():
    chain = _chain()
    _, t = _run(chain, 0.0, 1.0)
    outs, t = _run(chain, t, t + 0.45, heading=False)
    assert all(o.stop_reason is None for o in outs)
    outs, _ = _run(chain, t, t + 0.2, heading=False)
    stop = next(o for o in outs if o.stop_reason is not None)
    assert stop.stop_reason == StopReason.HEADING_LOST
    assert stop.v_mps == 0.0 and chain.mode == MODE_MANUAL


def test_rtk_loss_stops_by_default():
    chain = _chain()
    _, t = _run(chain, 0.0, 1.0)
    outs, _ = _run(chain, t, t + 0.1, mode=2)
    assert outs[0].stop_reason == StopReason.RTK_LOST
    assert outs[0].alerts == (StopReason.RTK_LOST, StopReason.SAFETY_STOP)
    assert outs[0].v_mps == 0.0 and chain.mode == MODE_MANUAL


def test_rtk_loss_slow_caps_at_25_percent_and_stays_in_auto():
    chain = _chain(rtk_loss="slow")
    _, t = _run(chain, 0.0, 2.0)
    outs, t = _run(chain, t, t + 1.0, mode=2)
    assert chain.mode == MODE_AUTO
    assert [o.alerts for o in outs].count((StopReason.RTK_LOST,)) == 1  # 0x04 once, no 0x08
    assert max(o.v_mps for o in outs) <= 0.25 * 2.59 + 1e-9
    outs, _ = _run(chain, t, t + 1.0, mode=3)
    assert max(o.v_mps for o in outs) > 0.25 * 2.59  # full speed back with RTK fixed


def test_vehicle_feedback_lost_zeroes_the_command_with_0x06():
    chain = _chain()
    _, t = _run(chain, 0.0, 1.0)
    outs, _ = _run(chain, t, t + 1.2, odometry=False)
    lost = [o for o in outs if StopReason.VEHICLE_LINK_LOST in o.alerts]
    assert len(lost) == 1
    after = outs[outs.index(lost[0]) :]
    assert all(o.v_mps == 0.0 and o.omega_radps == 0.0 for o in after)


def test_a_stop_never_resumes_by_itself_and_auto_clears_it():
    chain = _chain()
    _, t = _run(chain, 0.0, 1.0)
    _, t = _run(chain, t, t + 2.5, gps=False)
    assert chain.safety_stop is not None
    outs, t = _run(chain, t, t + 2.0)  # the GPS is back: still stopped
    assert all(o.v_mps == 0.0 for o in outs) and chain.mode == MODE_MANUAL
    chain.set_mode(MODE_AUTO)
    outs, _ = _run(chain, t, t + 1.0)
    assert chain.safety_stop is None and outs[-1].v_mps > 0


def test_auto_before_the_first_fix_waits_then_stops():
    chain = _chain()
    outs, t = _run(chain, 0.0, 1.0, gps=False)
    assert all(o.v_mps == 0.0 and o.stop_reason is None for o in outs)
    outs, _ = _run(chain, t, t + 1.2, gps=False)
    assert any(o.stop_reason == StopReason.GPS_LOST for o in outs)


def test_manual_speeds_pass_through_the_limiters():
    chain = _chain()
    chain.set_mode(MODE_MANUAL)
    chain.set_manual(0.5, 3.0)
    out = chain.step(0.0)
    assert out.v_mps == 0.5 and out.omega_radps == pytest.approx((0.5 - 0.2) / 0.34)
    chain.set_manual(-0.5, 3.0)  # backwards is allowed in manual, wheels still not opposite
    out = chain.step(0.05)
    vl, vr = out.v_mps - out.omega_radps * 0.34, out.v_mps + out.omega_radps * 0.34
    assert vl * vr >= 0 and math.isclose(out.v_mps, -0.5)


def test_bad_failsafe_parameters_are_named():
    with pytest.raises(ValueError, match="rtk_loss 'halt'"):
        FailsafeParams(rtk_loss="halt")


def test_stuck_commanded_but_not_moving_stops_with_0x02():
    chain = _chain()
    _, t = _run(chain, 0.0, 1.0)
    t_stuck = t
    stop = None
    while t < t_stuck + 4.0 and stop is None:
        chain.on_position(PositionMeasurement(t, 1.0, 0.0, 0.0, 0.0, 3), t)  # not moving
        chain.on_heading(HeadingMeasurement(t, 0.0), t)
        chain.on_odometry(OdometryMeasurement(t, 1.0, 1.0), t)  # wheels spin (mud)
        out = chain.step(t)
        stop = out if out.stop_reason is not None else None
        t += DT
    assert stop is not None and stop.stop_reason == StopReason.STUCK
    assert stop.alerts == (StopReason.STUCK, StopReason.SAFETY_STOP)
    assert t - t_stuck == pytest.approx(3.0, abs=0.15)


def test_leaving_the_geofence_stops_within_the_cycle():
    fence = ((-1.0, -5.0), (10.0, -5.0), (10.0, 5.0), (-1.0, 5.0))
    chain = _chain(geofence_local=fence)
    outs, t = _run(chain, 0.0, 9.5)  # x follows t: inside up to x = 10
    assert all(o.stop_reason is None for o in outs)
    outs, _ = _run(chain, t, t + 1.0)
    first_out = next(i for i, o in enumerate(outs) if o.stop_reason is not None)
    assert outs[first_out].alerts == (StopReason.SAFETY_STOP,)
    assert outs[first_out].v_mps == 0.0
    assert chain.stop_detail == "left the geofence"
    # The first cycle with x > 10 m is the one that stops.
    assert 10.0 < 9.5 + DT * (first_out + 1) <= 10.0 + 2 * DT


def test_cross_track_abort_after_acquisition():
    chain = _chain(max_xte_abort_m=1.0)
    _, t = _run(chain, 0.0, 1.0)  # on the line, moving: acquired
    outs = []
    y = 0.0
    while y < 1.3:
        chain.on_position(PositionMeasurement(t, t, y, 1.0, 0.0, 3), t)
        chain.on_heading(HeadingMeasurement(t, 0.0), t)
        chain.on_odometry(OdometryMeasurement(t, 1.0, 1.0), t)
        outs.append(chain.step(t))
        if outs[-1].stop_reason is not None:
            break
        t += DT
        y += 0.05
    assert outs[-1].stop_reason == StopReason.SAFETY_STOP
    assert 1.0 < y <= 1.05 + 1e-9


def test_outside_the_geofence_auto_is_stopped_again_but_manual_may_drive_back():
    fence = ((-1.0, -5.0), (10.0, -5.0), (10.0, 5.0), (-1.0, 5.0))
    chain = _chain(geofence_local=fence)
    _, t = _run(chain, 0.0, 9.5)
    _, t = _run(chain, t, t + 1.0)  # leaves: stopped
    assert chain.safety_stop == StopReason.SAFETY_STOP
    chain.set_mode(MODE_AUTO)  # the operator insists, still outside
    outs, t = _run(chain, t, t + 0.2, x=11.0)
    assert outs[0].stop_reason == StopReason.SAFETY_STOP
    chain.set_mode(MODE_MANUAL)
    chain.set_manual(0.5, 0.0)
    outs, _ = _run(chain, t, t + 0.5, x=10.5)
    assert all(o.stop_reason is None for o in outs) and outs[-1].v_mps == 0.5


def test_heading_rejected_for_half_a_second_stops_with_0x05():
    from altar.estimation.fusion import FusionEstimator, FusionParams

    route = Route()
    route.add(0, 0)
    route.add(100, 0)
    chain = OnboardChain(Helmsman(), FusionEstimator(FusionParams()), route, ChainParams())
    chain.set_mode(MODE_AUTO)
    t = 0.0
    while t < 3.0:  # healthy: the filter settles on heading 0
        _feed(chain, t)
        chain.step(t)
        t += DT
    stop = None
    t_fault = t
    while t < t_fault + 1.0 and stop is None:
        chain.on_position(PositionMeasurement(t, t, 0.0, 1.0, 0.0, 3), t)
        chain.on_heading(HeadingMeasurement(t, math.radians(40.0)), t)  # a stuck 40° off
        chain.on_odometry(OdometryMeasurement(t, 1.0, 1.0), t)
        out = chain.step(t)
        stop = out if out.stop_reason is not None else None
        t += DT
    assert stop is not None and stop.stop_reason == StopReason.HEADING_LOST
    assert t - t_fault == pytest.approx(0.55, abs=0.1)
    assert stop.v_mps == 0.0 and chain.mode == MODE_MANUAL


def test_entering_a_keep_out_area_of_the_geofence_stops():
    fence = ((-1.0, -5.0), (50.0, -5.0), (50.0, 5.0), (-1.0, 5.0))
    hole = ((20.0, -1.0), (22.0, -1.0), (22.0, 1.0), (20.0, 1.0))
    chain = _chain(geofence_local=fence, geofence_holes_local=(hole,))
    outs, t = _run(chain, 0.0, 19.5)  # x follows t: up to the hole's edge at x = 20
    assert all(o.stop_reason is None for o in outs)
    outs, _ = _run(chain, t, t + 1.0)
    first_out = next(i for i, o in enumerate(outs) if o.stop_reason is not None)
    assert outs[first_out].alerts == (StopReason.SAFETY_STOP,)
    assert chain.stop_detail == "entered a keep-out area of the geofence"
    assert 20.0 < 19.5 + DT * (first_out + 1) <= 20.0 + 2 * DT


def test_keep_out_rings_need_a_fence():
    with pytest.raises(ValueError, match="needs a geofence_local"):
        FailsafeParams(geofence_holes_local=(((0.0, 0.0), (1.0, 0.0), (1.0, 1.0)),))
