"""PROTOCOL_VERSION (id 300), defined here because pymavlink 2.4.50's dialects lack it: its CRC
extra is what pymavlink's own generator computes from the message's XML, and it round-trips."""

from __future__ import annotations

from pymavlink.dialects.v20 import common as mav
from pymavlink.generator import mavparse

from altar.mavlink.protocol_version import CRC_EXTRA, MSG_ID, ProtocolVersionMessage, register

XML = """<?xml version="1.0"?>
<mavlink><version>3</version><dialect>0</dialect><messages>
<message id="300" name="PROTOCOL_VERSION"><description>Version and capability of protocol
version.</description>
<field type="uint16_t" name="version">Currently active MAVLink version number * 100</field>
<field type="uint16_t" name="min_version">Minimum MAVLink version supported</field>
<field type="uint16_t" name="max_version">Maximum MAVLink version supported</field>
<field type="uint8_t[8]" name="spec_version_hash">The first 8 bytes of the git hash</field>
<field type="uint8_t[8]" name="library_version_hash">The first 8 bytes of the git hash</field>
</message></messages></mavlink>
"""


def test_crc_extra_is_the_generators(tmp_path):
    path = tmp_path / "pv.xml"
    path.write_text(XML)
    (msg,) = mavparse.MAVXML(str(path), "2.0").message
    assert (msg.id, msg.crc_extra, msg.wire_length) == (MSG_ID, CRC_EXTRA, 22)


def test_it_round_trips_through_pymavlink():
    register()
    tx, rx = mav.MAVLink(None, 1, 1), mav.MAVLink(None, 255, 190)
    sent = ProtocolVersionMessage(spec_version_hash=range(1, 9), library_version_hash=[7] * 8)
    (got,) = rx.parse_buffer(sent.pack(tx))
    assert got.get_type() == "PROTOCOL_VERSION"
    assert (got.version, got.min_version, got.max_version) == (200, 100, 200)
    assert list(got.spec_version_hash) == list(range(1, 9))
    assert list(got.library_version_hash) == [7] * 8
