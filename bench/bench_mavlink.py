"""MAVLink bandwidth per robot at the default stream rates, against the ALTAR protocol's statuses
carrying the same information at the same rates (the baseline, measured in the same run).

Both are real encodings of one robot state: the MAVLink messages come from the endpoint's own
builders (altar.mavlink.vehicle), packed by pymavlink as MAVLink 2 (trailing zeros truncated),
unsigned and signed; the ALTAR statuses from altar.protocol.encode.
"""

from __future__ import annotations

from pymavlink.dialects.v20 import common as mav

from altar.fake_robot import FakeRobot
from altar.mavlink.fake import FakeMavRobot
from altar.mavlink.vehicle import DEFAULT_RATES_HZ, MavlinkVehicle
from altar.mission.session import MissionSession
from altar.protocol import SensorId, encode
from altar.vehicle.params import ROBUROC4
from bench.table import print_table

#: The ALTAR statuses carrying what each MAVLink stream carries, at the same rate.
ALTAR_EQUIVALENT = {
    "HEARTBEAT": (SensorId.GUIDANCE,),
    "SYS_STATUS": (SensorId.GUIDANCE,),
    "GLOBAL_POSITION_INT": (SensorId.POSE,),
    "GPS_RAW_INT": (SensorId.GPS,),
    "ATTITUDE": (SensorId.DIFFERENTIAL,),
    "BATTERY_STATUS": (SensorId.BATTERY,),
}


def measure() -> list[tuple[str, float, int, int, int, float, float]]:
    t = [0.0]
    fake = FakeRobot(clock=lambda: t[0], wall=lambda: t[0])
    robot = FakeMavRobot(fake)
    vehicle = MavlinkVehicle(
        robot,
        MissionSession(),
        max_linear_mps=ROBUROC4.max_wheel_speed_mps,
        max_angular_radps=ROBUROC4.measured_max_yaw_rate_radps,
    )
    t[0] = 1.0
    plain = mav.MAVLink(None, 1, 1)
    signed = mav.MAVLink(None, 1, 1)
    signed.signing.secret_key = bytes(32)
    signed.signing.sign_outgoing = True
    rows = []
    for msgid, hz in DEFAULT_RATES_HZ.items():
        msg = vehicle.build(msgid, t[0])
        assert msg is not None, msgid
        n_plain = len(msg.pack(plain))
        n_signed = len(msg.pack(signed))
        name = msg.get_type()
        altar = 0
        for sensor in ALTAR_EQUIVALENT[name]:
            sample = fake.latest(sensor)
            assert sample is not None, sensor
            altar += len(encode(sample.status))
        rows.append((name, hz, n_plain, n_signed, altar, hz * n_plain, hz * altar))
    return rows


def main() -> None:
    rows = measure()
    table = [
        (name, hz, plain, signed, altar, bps, abps, bps / abps)
        for name, hz, plain, signed, altar, bps, abps in rows
    ]
    total = sum(r[5] for r in rows)
    total_signed = sum(r[1] * r[3] for r in rows)
    total_altar = sum(r[6] for r in rows)
    table.append(("total", "", "", "", "", total, total_altar, total / total_altar))
    print_table(
        "MAVLink bandwidth per robot at the default rates (application bytes, one link)",
        ("message", "Hz", "bytes", "signed bytes", "ALTAR bytes", "B/s", "ALTAR B/s", "ratio"),
        table,
    )
    print(
        f"total {total:.1f} B/s unsigned, {total_signed:.1f} B/s signed "
        f"({total_signed / total:.2f}× the unsigned); ALTAR baseline {total_altar:.1f} B/s"
    )


if __name__ == "__main__":
    main()
