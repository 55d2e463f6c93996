"""PROTOCOL_VERSION (message 300), which pymavlink 2.4.50's generated dialects lack.

Built the way the generated classes are (pymavlink's MAVLink_message does the framing, CRC and
signing); the CRC extra 217 is what pymavlink's own generator computes from the message's XML
definition (tests/mavlink checks it).
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from typing import Any, ClassVar

from pymavlink.dialects.v20 import common as mav

MSG_ID = 300
CRC_EXTRA = 217
#: MAVLink 2 spoken; MAVLink 1 understood (pymavlink parses both).
VERSION = 200
MIN_VERSION = 100
MAX_VERSION = 200


class ProtocolVersionMessage(mav.MAVLink_message):  # type: ignore[misc]
    id = MSG_ID
    msgname = "PROTOCOL_VERSION"
    # The attributes pymavlink's parser reads from a message class (as the generated ones have).
    fieldnames: ClassVar[list[str]] = [
        "version",
        "min_version",
        "max_version",
        "spec_version_hash",
        "library_version_hash",
    ]
    ordered_fieldnames: ClassVar[list[str]] = fieldnames
    fieldtypes: ClassVar[list[str]] = ["uint16_t", "uint16_t", "uint16_t", "uint8_t", "uint8_t"]
    fielddisplays_by_name: ClassVar[dict[str, str]] = {}
    fieldenums_by_name: ClassVar[dict[str, str]] = {}
    fieldunits_by_name: ClassVar[dict[str, str]] = {}
    native_format = bytearray(b"<HHHBB")
    orders: ClassVar[list[int]] = [0, 1, 2, 3, 4]
    lengths: ClassVar[list[int]] = [1, 1, 1, 8, 8]
    array_lengths: ClassVar[list[int]] = [0, 0, 0, 8, 8]
    crc_extra = CRC_EXTRA
    unpacker = struct.Struct("<HHH8B8B")
    instance_field = None
    instance_offset = -1

    def __init__(
        self,
        version: int = VERSION,
        min_version: int = MIN_VERSION,
        max_version: int = MAX_VERSION,
        spec_version_hash: Sequence[int] = (0,) * 8,
        library_version_hash: Sequence[int] = (0,) * 8,
    ) -> None:
        mav.MAVLink_message.__init__(self, MSG_ID, self.msgname)
        self._fieldnames = self.fieldnames
        self._instance_field = None
        self._instance_offset = -1
        self.version = version
        self.min_version = min_version
        self.max_version = max_version
        self.spec_version_hash = list(spec_version_hash)
        self.library_version_hash = list(library_version_hash)

    def pack(self, mav_: Any, force_mavlink1: bool = False) -> bytes:
        payload = self.unpacker.pack(
            self.version,
            self.min_version,
            self.max_version,
            *self.spec_version_hash,
            *self.library_version_hash,
        )
        data: bytes = self._pack(mav_, self.crc_extra, payload, force_mavlink1=force_mavlink1)
        return data


def register() -> None:
    """Let pymavlink's parsers decode it too (ground-station side, tests)."""
    mav.mavlink_map[MSG_ID] = ProtocolVersionMessage
