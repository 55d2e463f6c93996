"""The sans-IO MAVLink vehicle on the in-memory robot: driven by the times it is given."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mav

from altar.fake_robot import FakeRobot
from altar.mavlink.fake import FakeMavRobot
from altar.mavlink.missions import UPLOAD_RETRIES, UPLOAD_RETRY_S
from altar.mavlink.vehicle import MavlinkVehicle
from altar.mission.session import MissionSession
from altar.vehicle.params import ROBUROC4

LINK = "link"
GCS = mav.MAVLink(None, 255, 190)


def _vehicle():
    t = [0.0]
    fake = FakeRobot(clock=lambda: t[0], wall=lambda: t[0])
    v = MavlinkVehicle(
        FakeMavRobot(fake),
        MissionSession(),
        max_linear_mps=ROBUROC4.max_wheel_speed_mps,
        max_angular_radps=ROBUROC4.measured_max_yaw_rate_radps,
    )
    v.add_link(LINK, 0, 0.0)
    return v, t


def _decoded(msg):
    """Through the wire and back, as the endpoint would hand it over."""
    rx = mav.MAVLink(None, 1, 1)
    return rx.parse_buffer(msg.pack(GCS))[0]


def test_a_stalled_upload_is_asked_again_every_second_then_cancelled():
    v, _t = _vehicle()
    out = v.receive(LINK, _decoded(mav.MAVLink_mission_count_message(1, 1, 3, 0)), 0, 0.0, 0.0)
    assert [s.msg.get_type() for s in out] == ["MISSION_REQUEST_INT"]
    asks = []
    wall = 0.0
    heartbeat = _decoded(mav.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3))
    for _ in range(200):
        wall += 0.05
        v.receive(LINK, heartbeat, int(wall * 100), wall, wall)  # the station stays present
        sent = [s.msg for s in v.tick(int(wall * 100), wall, wall)]
        asks += [
            (wall, m.get_type(), getattr(m, "type", None))
            for m in sent
            if "MISSION" in m.get_type() and m.get_type() != "MISSION_CURRENT"
        ]
    requests = [a for a in asks if a[1] == "MISSION_REQUEST_INT"]
    acks = [a for a in asks if a[1] == "MISSION_ACK"]
    assert len(requests) == UPLOAD_RETRIES
    gaps = [b[0] - a[0] for a, b in zip([(0.0,), *requests], requests, strict=False)]
    assert all(abs(g - UPLOAD_RETRY_S) < 0.06 for g in gaps)
    assert acks and acks[0][2] == mav.MAV_MISSION_OPERATION_CANCELLED


def test_a_ground_station_silent_for_the_link_timeout_is_forgotten():
    v, _t = _vehicle()
    v.receive(LINK, _decoded(mav.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)), 0, 0.0, 0.0)
    assert len(v.ground_stations()) == 1
    v.tick(100, 4.9, 4.9)
    assert len(v.ground_stations()) == 1
    v.tick(600, 5.1, 5.1)
    assert v.ground_stations() == []


@settings(max_examples=200, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.sampled_from([400, 176, 300, 224, 512, 511, 185, 178, 22, 0, 65535]),
            st.lists(st.floats(allow_nan=True, allow_infinity=True, width=32), min_size=7,
                     max_size=7),
        ),
        max_size=12,
    )
)  # fmt: skip
def test_any_command_sequence_gets_one_ack_each_and_never_raises(commands):
    v, t = _vehicle()
    for i, (cmd, p) in enumerate(commands):
        t[0] = i * 0.1
        out = v.receive(
            LINK, _decoded(mav.MAVLink_command_long_message(1, 1, cmd, 0, *p)), i, t[0], t[0]
        )
        acks = [s.msg for s in out if s.msg.get_type() == "COMMAND_ACK"]
        assert len(acks) == 1 and acks[0].command == cmd
        v.tick(i * 10, t[0], t[0])
