"""MAVLink endpoint robustness (`make fuzz`): 10^5 mutated MAVLink frames through the endpoint's
own input path (pymavlink robust parsing → the sans-IO vehicle → the in-memory robot), unsigned and
with signing on. The endpoint must survive; the only errors allowed are the declared ones
(pymavlink's BAD_DATA: bad CRC, length, prefix, unknown id, missing or bad signature). An
exception out of the vehicle is a failure. With signing on, nothing may be applied.
"""

from __future__ import annotations

import argparse
import random
import sys
import time
from collections import Counter
from collections.abc import Sequence
from typing import Any

from pymavlink.dialects.v20 import common as mav

from altar.fake_robot import FakeRobot
from altar.mavlink.config import MavlinkConfig
from altar.mavlink.endpoint import MavlinkEndpoint
from altar.mavlink.fake import FakeMavRobot
from altar.mavlink.params import Param, ParamTable
from altar.mavlink.vehicle import MavlinkVehicle
from altar.mission.session import MissionSession
from altar.rtk.rtcm import encode_1005, frame
from altar.vehicle.params import ROBUROC4
from bench.fuzz import mutate
from bench.table import print_table


def corpus() -> list[bytes]:
    gcs = mav.MAVLink(None, 255, 190)
    c = mav.MAV_CMD_DO_SET_MODE
    msgs: list[Any] = [
        mav.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3),
        mav.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0),
        mav.MAVLink_command_long_message(1, 1, 400, 0, 0, 21196, 0, 0, 0, 0, 0),
        mav.MAVLink_command_long_message(1, 1, c, 0, 1, 10, 0, 0, 0, 0, 0),
        mav.MAVLink_command_long_message(1, 1, c, 0, 1, 0, 0, 0, 0, 0, 0),
        mav.MAVLink_command_long_message(1, 1, 300, 0, 0, 0, 0, 0, 0, 0, 0),
        mav.MAVLink_command_long_message(1, 1, 512, 0, 148, 0, 0, 0, 0, 0, 0),
        mav.MAVLink_command_long_message(1, 1, 511, 0, 30, 1000, 0, 0, 0, 0, 0),
        mav.MAVLink_command_long_message(1, 1, 185, 0, 1, 0, 0, 0, 0, 0, 0),
        mav.MAVLink_command_int_message(1, 1, 0, 224, 0, 0, 2, 0, 0, 0, 0, 0, 0),
        mav.MAVLink_mission_count_message(1, 1, 3, 0),
        mav.MAVLink_mission_item_int_message(
            1, 1, 1, 6, 16, 0, 1, 0, 0, 0, 0, 570147000, 99860000, 0, 0
        ),
        mav.MAVLink_mission_item_int_message(
            1, 1, 2, 6, 16, 0, 1, 0, 0, 0, 0, 570148000, 99860000, 0, 0
        ),
        mav.MAVLink_mission_item_message(1, 1, 0, 0, 16, 0, 1, 0, 0, 0, 0, 57.0, 9.9, 0, 0),
        mav.MAVLink_mission_request_list_message(1, 1, 0),
        mav.MAVLink_mission_request_int_message(1, 1, 1, 0),
        mav.MAVLink_mission_clear_all_message(1, 1, 0),
        mav.MAVLink_mission_set_current_message(1, 1, 1),
        mav.MAVLink_mission_ack_message(1, 1, 0, 0),
        mav.MAVLink_param_request_list_message(1, 1),
        mav.MAVLink_param_request_read_message(1, 1, b"SPEED_SCALE", -1),
        mav.MAVLink_param_set_message(1, 1, b"SPEED_SCALE", 0.5, 9),
        mav.MAVLink_manual_control_message(1, 500, 0, 0, 100, 0),
        mav.MAVLink_set_mode_message(1, 1, 0),
        mav.MAVLink_gps_rtcm_data_message(
            0, 25, frame(encode_1005(1, (1.0, 2.0, 3.0))).ljust(180, b"\0")
        ),
        mav.MAVLink_gps_rtcm_data_message(1, 180, bytes(range(180))),
    ]
    out = []
    for m in msgs:
        out.append(m.pack(gcs))
        gcs.seq = (gcs.seq + 1) % 256
    return out


def run(n: int, seed: int, signed: bool) -> dict[str, Any]:
    rng = random.Random(seed)
    t = [0.0]
    fake = FakeRobot(clock=lambda: t[0], wall=lambda: t[0])
    session = MissionSession()
    value = [1.0]

    def put(v: float) -> None:
        value[0] = v

    params = ParamTable([Param("SPEED_SCALE", "speed scale", lambda: value[0], put, 0.01, 1.0)])
    forwarded: list[bytes] = []
    vehicle = MavlinkVehicle(
        FakeMavRobot(fake), session, params=params, max_linear_mps=ROBUROC4.max_wheel_speed_mps,
        max_angular_radps=ROBUROC4.measured_max_yaw_rate_radps, on_rtcm=forwarded.append,
    )  # fmt: skip
    endpoint = MavlinkEndpoint(
        vehicle, MavlinkConfig(), clock=lambda: t[0], wall=lambda: t[0],
        key=bytes(range(32)) if signed else None,
    )  # fmt: skip
    out = bytearray()
    link = endpoint._add_link(("fuzz",), out.extend, 0.0)
    failures: Counter[str] = Counter()
    samples: list[str] = []
    receive = vehicle.receive

    def guarded(*a: Any, **k: Any) -> Any:
        try:
            return receive(*a, **k)
        except Exception as e:
            failures[type(e).__name__] += 1
            if len(samples) < 5:
                samples.append(f"{type(e).__name__}: {e}")
            raise

    vehicle.receive = guarded  # type: ignore[method-assign]
    frames = corpus()
    t0 = time.perf_counter()
    for i in range(n):
        data = mutate(rng, rng.choice(frames), frames)
        t[0] += 0.001
        endpoint._feed(link, data, t[0])
        if i % 100 == 0:
            endpoint._send(vehicle.tick(int(t[0] / 0.01), t[0], t[0]))
    seconds = time.perf_counter() - t0
    # Still alive: a valid request gets its answer.
    before = len(out)
    gcs = mav.MAVLink(None, 254, 190)
    if signed:
        gcs.signing.secret_key = bytes(range(32))
        gcs.signing.sign_outgoing = True
        gcs.signing.timestamp = link.codec.signing.timestamp + 1
    endpoint._feed(
        link, mav.MAVLink_command_long_message(1, 1, 512, 0, 148, 0, 0, 0, 0, 0, 0).pack(gcs), t[0]
    )
    alive = len(out) > before
    st = endpoint.stats
    return {
        "frames": n,
        "decoded": st.frames_in,
        "declared": st.bad_frames + st.signature_rejected - sum(failures.values()),
        "signature": st.signature_rejected,
        "failures": sum(failures.values()),
        "samples": samples,
        "alive": alive,
        "rtcm": len(forwarded),
        "seconds": seconds,
    }


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m bench.fuzz_mavlink", description=__doc__.split("\n\n")[0]
    )
    p.add_argument("--frames", type=int, default=100_000, help="mutated frames per mode (1e5)")
    p.add_argument("--seed", type=int, default=2011)
    p.add_argument("--quick", action="store_true", help="2000 frames (a smoke test)")
    args = p.parse_args(argv)
    n = 2000 if args.quick else args.frames
    rows = []
    ok = True
    for signed in (False, True):
        r = run(n, args.seed, signed)
        applied = r["decoded"] - 1 if signed else r["decoded"]  # the final signed probe
        rows.append(
            [
                "signed" if signed else "unsigned",
                r["frames"],
                r["decoded"],
                r["declared"],
                r["signature"],
                r["failures"],
                "yes" if r["alive"] else "NO",
                r["frames"] / r["seconds"],
            ]
        )
        for s in r["samples"]:
            print(f"FAILURE ({'signed' if signed else 'unsigned'}): {s}")
        ok = ok and r["failures"] == 0 and r["alive"] and (not signed or applied == 0)
    print_table(
        "MAVLink endpoint: mutated frames through pymavlink and the vehicle",
        ["mode", "frames", "decoded", "declared errors", "of which signature", "failures",
         "alive after", "frames/s"],
        rows,
    )  # fmt: skip
    print("OK" if ok else "FAILED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
