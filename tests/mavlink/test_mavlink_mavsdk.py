"""MAVSDK (the native 4.x binding, offline) as the ground station of the simulated `altar robot`:
find the vehicle, read telemetry, upload a 3-item mission and download it back, arm and start
(the robot drives it and stops within 0.15 m of the last item), hold, clear."""

from __future__ import annotations

import asyncio
import math

from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.mission_raw import MissionItem, MissionRawAsync
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync
from pymavlink.dialects.v20 import common as mav

from altar.geo import LocalFrame
from altar.protocol import Mode
from altar.runtime.simulated import default_scenario

ROUTE_M = [(0.0, 0.0), (12.0, 0.0), (12.0, 6.0)]


async def _first(agen, timeout=10.0):
    async def first():
        async for item in agen:
            return item
        return None

    return await asyncio.wait_for(first(), timeout)


def test_mavsdk_finds_reads_uploads_downloads_drives_holds_and_clears(robot_with_mavlink, port_of):
    sc = default_scenario()
    frame = LocalFrame.at(*sc.origin)
    points = [frame.to_latlon(x, y) for x, y in ROUTE_M]

    async def main():
        async with robot_with_mavlink(scenario=sc) as robot:
            cfg = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
            async with Mavsdk(cfg) as m:
                await m.add_any_connection(f"udpout://127.0.0.1:{port_of(robot)}")
                system = await m.first_autopilot(timeout_s=10.0)
                assert system is not None
                identity = (int(await system.autopilot_type()), int(await system.vehicle_type()))
                tel = TelemetryAsync(system)
                pos = await _first(tel.subscribe_position())
                mode = await _first(tel.subscribe_flight_mode())
                armed_before = await _first(tel.subscribe_armed())
                gps = await _first(tel.subscribe_gps_info())
                loop = asyncio.get_running_loop()
                deadline = loop.time() + 10
                health = await _first(tel.subscribe_health())
                while not health.is_global_position_ok and loop.time() < deadline:
                    health = await _first(tel.subscribe_health())

                mission = MissionRawAsync(system)
                lat0, lon0 = sc.origin
                items = [
                    MissionItem(0, mav.MAV_FRAME_GLOBAL, 16, 0, 1, 0, 0, 0, 0,
                                round(lat0 * 1e7), round(lon0 * 1e7), 0, 0)
                ]  # fmt: skip
                for i, (lat, lon) in enumerate(points):
                    items.append(
                        MissionItem(i + 1, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 16, int(i == 0),
                                    1, 0, 0, 0, 0, round(lat * 1e7), round(lon * 1e7), 0, 0)
                    )  # fmt: skip
                await mission.upload_mission(items)
                route = list(robot.runtime.robot.waypoints())
                down = await mission.download_mission()

                action = ActionAsync(system)
                await action.arm()
                armed = await _first(tel.subscribe_armed())
                await mission.start_mission()
                mode_started = robot.runtime.controller.mode
                loop = asyncio.get_running_loop()
                deadline = loop.time() + 60
                finished = False
                while loop.time() < deadline:
                    progress = await mission.mission_progress()
                    out = robot.runtime.controller.last_output
                    if progress.current == progress.total and out and not out.route_active:
                        finished = True
                        break
                    await asyncio.sleep(0.05)
                await asyncio.sleep(0.5)  # stand still
                x, y = robot.world.state.x_m, robot.world.state.y_m
                await action.hold()
                mode_held = robot.runtime.controller.mode
                rover_mode = robot.runtime.mavlink.vehicle.rover_mode()
                await mission.clear_mission()
                cleared = list(robot.runtime.robot.waypoints())
        return (
            (gps, health),
            identity,
            pos,
            mode,
            armed_before,
            route,
            down,
            armed,
            mode_started,
            finished,
            (
                x,
                y,
            ),
            mode_held,
            rover_mode,
            cleared,
        )

    (sensors, identity, pos, mode, armed_before, route, down, armed, started, finished, xy, held,
     rover_mode, cleared) = asyncio.run(main())  # fmt: skip
    gps, health = sensors
    assert gps.fix_type.name == "RTK_FIXED" and gps.num_satellites > 0
    assert health.is_global_position_ok and health.is_home_position_ok and health.is_armable
    assert health.is_magnetometer_calibration_ok  # the heading calibration
    # ArduPilot (MAVSDK's Autopilot.ARDUPILOT = 2), a ground rover (Vehicle.ROVER = 4)
    assert identity == (2, 4)
    assert math.isclose(pos.latitude_deg, sc.origin[0], abs_tol=1e-6)
    assert math.isclose(pos.longitude_deg, sc.origin[1], abs_tol=1e-6)
    assert mode.name == "HOLD" and armed_before is False
    assert len(route) == 3
    for (lat, lon), (rlat, rlon) in zip(points, route, strict=True):
        assert abs(lat - rlat) < 1e-7 and abs(lon - rlon) < 1e-7
    assert [d.seq for d in down] == [0, 1, 2, 3]
    for d, (lat, lon) in zip(down[1:], points, strict=True):
        assert (
            d.command == 16
            and abs(d.x - round(lat * 1e7)) <= 1
            and abs(d.y - round(lon * 1e7)) <= 1
        )
    assert armed is True and started == int(Mode.AUTO)
    assert finished
    last = ROUTE_M[-1]
    stop_error_m = math.hypot(xy[0] - last[0], xy[1] - last[1])
    print(f"\nMAVSDK mission: stands {stop_error_m:.3f} m from the last item")
    assert stop_error_m <= 0.15
    assert held == int(Mode.MANUAL) and rover_mode == 4
    assert cleared == []
