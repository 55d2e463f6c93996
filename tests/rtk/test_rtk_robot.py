"""Corrections end to end on the simulated robot: GPS_RTCM_DATA fragments from a pymavlink
ground station reach the emulated MB100 (CRC-checked), which is RTK fixed only while they come
([sensors] rtcm_timeout_s); losing them in auto gives float, the RTK failsafe's stop, and 0x0C."""

from __future__ import annotations

import asyncio
import os

from conftest import Gcs, mavlink_port, mavlink_robot
from pymavlink.dialects.v20 import common as mav

from altar.estimation.measurements import MODE_RTK_FIXED, MODE_RTK_FLOAT
from altar.geo import LocalFrame
from altar.protocol import DiagnosticsFlag, Mode
from altar.rtk.fragments import fragment
from altar.rtk.rtcm import encode_1005, frame
from altar.sim.scenario import DEFAULT_ORIGIN, parse_scenario

TIMEOUT_S = 1.5  # robot seconds, both in the receiver and in the robot's monitor


def _scenario():
    return parse_scenario(
        {
            "name": "rtk-corrections",
            "origin": {"lat": DEFAULT_ORIGIN[0], "lon": DEFAULT_ORIGIN[1]},
            "waypoints": [[0.0, 0.0], [60.0, 0.0]],
            "start": {"x": 0.0, "y": 0.0, "heading_deg": 0.0},
            "sensors": {"rtcm_timeout_s": TIMEOUT_S},
        },
        "<rtk test>",
    )


STATION = frame(encode_1005(3, (3_454_000.0, 601_000.0, 5_322_000.0)))
MSM7 = frame(bytes((1077 >> 4, (1077 & 0xF) << 4)) + os.urandom(398))  # 3 fragments
CORRUPT = bytearray(frame(bytes((1077 >> 4, (1077 & 0xF) << 4)) + b"\x01" * 50))
CORRUPT[20] ^= 0xFF


def _send_rtcm(g: Gcs, message: bytes, seq: int) -> None:
    for flags, data in fragment(message, seq):
        padded = data + bytes(180 - len(data))
        g.send(mav.MAVLink_gps_rtcm_data_message(flags, len(data), padded))


def test_corrections_keep_the_fix_and_their_loss_stops_auto():
    sc = _scenario()
    frame_ = LocalFrame.at(*sc.origin)

    async def main():
        async with mavlink_robot(scenario=sc, correction_timeout_s=TIMEOUT_S) as robot:
            rt = robot.runtime
            modes: list[tuple[float, int]] = []
            errors: list[tuple[float, int]] = []
            rt.topics.gps_position.subscribe(lambda m: modes.append((m.t_rx_s, m.position_mode)))
            rt.topics.system_error.subscribe(lambda e: errors.append((e.t_s, int(e.code))))
            g = Gcs(mavlink_port(robot))
            g.heartbeat()
            await g.wait_for("HEARTBEAT")
            float_before = await g.wait_for("GPS_RAW_INT")
            feeding = True

            async def feed():
                seq = 0
                while feeding:
                    _send_rtcm(g, STATION, seq)
                    _send_rtcm(g, MSM7, seq + 1)
                    _send_rtcm(g, bytes(CORRUPT), seq + 2)
                    seq = (seq + 3) % 32
                    g.heartbeat()
                    await asyncio.sleep(0.05)

            feeder = asyncio.create_task(feed())
            fixed = await g.wait_for("GPS_RAW_INT", lambda m: m.fix_type == 6, timeout=10)
            diag_flowing = rt.robot.diagnostics()  # status 0x15, as MCC clients get it
            await g.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
            await g.upload(
                [
                    (16, 6, *frame_.to_latlon(0.0, 0.0)),
                    (16, 6, *frame_.to_latlon(60.0, 0.0)),
                ]
            )
            assert await g.command(mav.MAV_CMD_MISSION_START) == mav.MAV_RESULT_ACCEPTED
            loop = asyncio.get_running_loop()
            deadline = loop.time() + 20
            while loop.time() < deadline and robot.world.true_speeds()[0] < 0.5:
                g.heartbeat()
                await asyncio.sleep(0.05)
            moving = robot.world.true_speeds()[0]
            feeding = False
            await feeder
            t_last = rt.rtcm.monitor.last_t_s
            deadline = loop.time() + 20
            seen = {c for _, c in errors}
            while loop.time() < deadline and not {0x04, 0x08, 0x0C} <= seen:
                seen = {c for _, c in errors}
                g.heartbeat()
                await asyncio.sleep(0.05)
            mode_after = rt.controller.mode
            diag_lost = rt.robot.diagnostics()
            lost_text = await g.wait_for("STATUSTEXT", lambda m: "0x0C" in m.text)
            stats = rt.rtcm.stats["mavlink"]
            board = robot.gps_emulator.device.rtcm
            g.close()
        return (float_before, fixed, moving, t_last, modes, errors, mode_after, lost_text,
                stats, board, diag_flowing, diag_lost)  # fmt: skip

    (float_before, fixed, moving, t_last, modes, errors, mode_after, lost_text, stats,
     board, diag_flowing, diag_lost) = asyncio.run(main())  # fmt: skip
    flowing = DiagnosticsFlag.CORRECTIONS_FLOWING
    assert diag_flowing.flags & flowing and 0.0 <= diag_flowing.correction_age_s < TIMEOUT_S
    assert not diag_lost.flags & flowing and diag_lost.correction_age_s > TIMEOUT_S
    assert float_before.fix_type == mav.GPS_FIX_TYPE_RTK_FLOAT  # no corrections yet: float
    assert fixed.fix_type == mav.GPS_FIX_TYPE_RTK_FIXED and moving >= 0.5
    assert t_last is not None
    t_float = next(t for t, m in modes if t > t_last and m == MODE_RTK_FLOAT)
    t_rtk_lost = next(t for t, c in errors if c == 0x04 and t > t_last)
    t_corrections_lost = next(t for t, c in errors if c == 0x0C)
    assert all(m == MODE_RTK_FIXED for t, m in modes if t_last + 0.2 < t < t_last + TIMEOUT_S)
    assert t_float - t_last >= TIMEOUT_S
    assert t_float <= t_rtk_lost and any(c == 0x08 for t, c in errors if t >= t_rtk_lost)
    assert t_corrections_lost - t_last >= TIMEOUT_S
    assert mode_after == int(Mode.MANUAL) and "RTK_CORRECTIONS_LOST" in lost_text.text
    # only CRC-valid frames reach the receiver: the corrupted one never does
    assert stats.crc_failures > 0 and stats.frames == board.frames and board.crc_failures == 0
    print(
        f"\nreaction (robot s): corrections lost → float {t_float - t_last:.2f}, "
        f"float → RTK failsafe stop {t_rtk_lost - t_float:.2f}, "
        f"→ 0x0C {t_corrections_lost - t_last:.2f}"
    )
