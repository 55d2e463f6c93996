"""GPS time on the simulated robots: the receiver's epoch offsets the robot's clock (and steps it),
the chain learns the offset, and a suspect configuration (0x0A) reaches the MCC without a stop."""

from __future__ import annotations

import asyncio
import dataclasses

import pytest

from altar.client import MccClient
from altar.control.failsafe import StopReason
from altar.estimation.clock import wrap_day
from altar.geo import LocalFrame
from altar.protocol import DiagnosticsFlag, DiagnosticsStatus, SensorId
from altar.runtime.clock import gps_epoch_for
from altar.runtime.inprocess import InProcessRobot
from altar.runtime.simulated import SimulatedRobot, SimulatedRobotOptions
from altar.sim.gps_emulator import Mb100Params, format_pos
from altar.sim.scenario import parse_scenario

ORIGIN = {"lat": 57.0147, "lon": 9.986}


def _scenario(sensors: dict[str, object], length_m: float = 20.0) -> object:
    return parse_scenario(
        {"origin": ORIGIN, "waypoints": [[0, 0], [length_m, 0]], "sensors": sensors}
    )


def test_epoch_puts_the_robot_clock_off_gps_time_wrapped_per_day():
    for offset in (0.0, 0.3, -0.3, 3600.3, -7200.0, 86399.9):
        epoch = gps_epoch_for(offset)
        assert 0.0 <= epoch < 86400.0
        for t in (0.0, 12.34, 50000.0):  # robot clock = world time in the simulated robot
            gps_time_of_day = (epoch + t) % 86400.0
            assert wrap_day(t - gps_time_of_day) == pytest.approx(wrap_day(offset), abs=1e-6)


def test_byte_level_emulator_epoch_follows_offset_and_steps(tmp_path):
    sc = _scenario({"gps_clock_offset_s": 3600.3, "gps_clock_steps": [[3605.3, 2.0]]})
    robot = SimulatedRobot(SimulatedRobotOptions(sc, listen_port=0))
    try:
        assert robot._gps_epoch() == pytest.approx(gps_epoch_for(3600.3))
        robot.world.advance(4.9)  # robot clock 3605.2: before the step
        assert robot._gps_epoch() == pytest.approx(gps_epoch_for(3600.3))
        robot.world.advance(5.1)  # stepped 2 s forward
        assert robot._gps_epoch() == pytest.approx(gps_epoch_for(3602.3))
    finally:
        robot._tmp.cleanup()
    # The sentence carries the fix's true time plus that epoch: 22:59:59.70 at world time 0.
    fix = dataclasses.make_dataclass(
        "Fix",
        [
            ("t_fix_s", float),
            ("lat_deg", float),
            ("lon_deg", float),
            ("alt_m", float),
            ("speed_mps", float),
            ("course_deg", float),
            ("position_mode", int),
            ("satellites", int),
        ],
    )(0.0, 57.0, 10.0, 40.0, 0.0, 0.0, 3, 12)
    line = format_pos(fix, Mb100Params(), utc_at_t0_s=gps_epoch_for(3600.3))
    assert b",225959.70," in line


async def _drive(robot: InProcessRobot, sc: object, errors: list[int]) -> DiagnosticsStatus:
    c = await MccClient.connect("127.0.0.1", robot.port, on_system_error=errors.append)
    frame = LocalFrame.at(*sc.origin)  # type: ignore[attr-defined]
    for x, y in sc.waypoints:  # type: ignore[attr-defined]
        await c.add_waypoint(*frame.to_latlon(x, y))
    await c.set_mode(1)
    deadline = asyncio.get_running_loop().time() + 20.0
    while robot.runtime.planner.route.active_segment() is not None:
        assert robot.runtime.controller.mode == 1, f"stopped: {errors}"
        assert asyncio.get_running_loop().time() < deadline
        await asyncio.sleep(0.01)
    await c.subscribe(SensorId.DIAGNOSTICS, hz=20)
    async for item in c.statuses():
        if isinstance(item.status, DiagnosticsStatus):
            await c.close()
            return item.status
    raise AssertionError("no Diagnostics")


def test_in_process_robot_two_hours_behind_with_jitter_reaches_the_end():
    sc = _scenario(
        {"gps_clock_offset_s": -7200.7, "gps_latency_s": 0.08, "gps_latency_jitter_s": 0.04}
    )

    async def main():
        errors: list[int] = []
        async with InProcessRobot(sc, time_scale=20.0) as robot:
            diag = await _drive(robot, sc, errors)
        return diag, errors

    diag, errors = asyncio.run(main())
    assert 0x05 not in errors and 0x08 not in errors and 0x03 not in errors
    assert diag.flags & DiagnosticsFlag.CLOCK_SETTLED
    assert diag.clock_offset_s == pytest.approx(-7200.7, abs=0.05)
    assert diag.gps_latency_s == pytest.approx(0.08, abs=0.05)


def test_a_suspect_configuration_reaches_the_mcc_as_0x0a_and_is_not_a_stop():
    sc = _scenario({}, length_m=30.0)

    async def main():
        errors: list[int] = []
        async with InProcessRobot(sc, time_scale=20.0) as robot:
            chain = robot.runtime.controller.chain
            step = chain.step
            raised = False

            def step_with_alert(t_s: float):  # the chain's monitor raising its alert once
                nonlocal raised
                out = step(t_s)
                if out.route_active and not raised:
                    raised = True
                    return dataclasses.replace(out, alerts=(*out.alerts, StopReason.CONFIG_SUSPECT))
                return out

            chain.step = step_with_alert  # type: ignore[method-assign]
            await _drive(robot, sc, errors)
        return errors

    errors = asyncio.run(main())
    assert errors == [0x0A]  # once, and the route ran to its end in auto


def test_preloaded_route_starts_on_the_scenario_s_start_segment():
    sc = parse_scenario(
        {
            "origin": ORIGIN,
            "waypoints": [[0, 0], [10, 0], [10, 10], [0, 10]],
            "start_segment": 2,
            "start": {"x": 9.0, "y": 9.0, "heading_deg": 90.0},
        }
    )

    async def main():
        robot = SimulatedRobot(SimulatedRobotOptions(sc, listen_port=0, preload_route=True))
        await robot.start()
        try:
            return robot.runtime.planner.route.cursor, len(robot.runtime.planner.get_waypoints())
        finally:
            await robot.stop()

    assert asyncio.run(main()) == (2, 4)
