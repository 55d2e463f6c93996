"""The failsafes judge the estimator's health: a GPS gap it bridges and degauss spikes it rejects
do not stop the robot; the same gap beyond the bridge limit does."""

from __future__ import annotations

import asyncio

from altar.client import MccClient
from altar.geo import LocalFrame
from altar.runtime.inprocess import InProcessRobot
from altar.sim.scenario import parse_scenario


def _scenario(outage):
    return parse_scenario(
        {
            "origin": {"lat": 57.0147, "lon": 9.986},
            "waypoints": [[0, 0], [25, 0], [25, 6]],
            "controller": "default",
            "seed": 4,
            "sensors": {
                "gps_noise_m": 0.01,
                "gps_antenna_m": [-0.5, 0.3],
                "mag_noise_deg": 0.5,
                "degauss": {"period_s": 3.0, "duration_s": 0.2, "amplitude_deg": 12.0},
                "gps_outages": [outage],
            },
        }
    )


async def _drive(sc):
    errors: list[int] = []
    async with InProcessRobot(sc, time_scale=20.0) as robot:
        c = await MccClient.connect("127.0.0.1", robot.port, on_system_error=errors.append)
        frame = LocalFrame.at(*sc.origin)
        for x, y in sc.waypoints:
            await c.add_waypoint(*frame.to_latlon(x, y))
        await c.set_mode(1)
        while robot.clock.now() < 30.0 and not errors:
            await asyncio.sleep(0.01)
        end = robot.world.state
        await c.close()
    return errors, end


def test_a_bridged_outage_and_rejected_spikes_do_not_stop_the_robot():
    errors, end = asyncio.run(_drive(_scenario([5.0, 6.5])))
    assert errors == []
    assert abs(end.x_m - 25.0) < 0.1 and abs(end.y_m - 6.0) < 0.1  # the route was driven


def test_an_outage_beyond_the_bridge_limit_stops_it():
    errors, _ = asyncio.run(_drive(_scenario([5.0, 9.0])))
    assert errors[:2] == [0x03, 0x08]
