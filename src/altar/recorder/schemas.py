"""The channels of a recording: topic, schema name and JSON schema.

Foxglove's panels look for its well-known schema names (the Map for `foxglove.LocationFix`, the 3D
panel for `foxglove.FrameTransform`, the Log panel for `foxglove.Log`); they are written here as
JSON schemas with JSON messages, which Foxglove and Lichtblick read like their protobuf twins.
Everything else is an `altar.*` JSON-schema channel whose schema name stays stable.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any

_TIME: dict[str, Any] = {
    "type": "object",
    "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}},
}
_VEC3: dict[str, Any] = {
    "type": "object",
    "properties": {k: {"type": "number"} for k in "xyz"},
}
_QUAT: dict[str, Any] = {
    "type": "object",
    "properties": {k: {"type": "number"} for k in "xyzw"},
}

LOCATION_FIX: dict[str, Any] = {
    "title": "foxglove.LocationFix",
    "description": "A navigation satellite fix for any Global Navigation Satellite System",
    "type": "object",
    "properties": {
        "timestamp": _TIME,
        "frame_id": {"type": "string"},
        "latitude": {"type": "number"},
        "longitude": {"type": "number"},
        "altitude": {"type": "number"},
        "position_covariance": {
            "type": "array",
            "items": {"type": "number"},
            "minItems": 9,
            "maxItems": 9,
        },
        "position_covariance_type": {"type": "integer"},
    },
}
FRAME_TRANSFORM: dict[str, Any] = {
    "title": "foxglove.FrameTransform",
    "description": "A transform between two reference frames in 3D space",
    "type": "object",
    "properties": {
        "timestamp": _TIME,
        "parent_frame_id": {"type": "string"},
        "child_frame_id": {"type": "string"},
        "translation": _VEC3,
        "rotation": _QUAT,
    },
}
LOG: dict[str, Any] = {
    "title": "foxglove.Log",
    "description": "A log message",
    "type": "object",
    "properties": {
        "timestamp": _TIME,
        "level": {"type": "integer", "description": "1 debug, 2 info, 3 warning, 4 error, 5 fatal"},
        "message": {"type": "string"},
        "name": {"type": "string"},
        "file": {"type": "string"},
        "line": {"type": "integer"},
    },
}


def _altar(name: str, description: str) -> dict[str, Any]:
    return {"title": name, "description": description, "type": "object"}


@dataclass(frozen=True, slots=True)
class ChannelSpec:
    topic: str
    schema_name: str
    schema: dict[str, Any]

    @property
    def schema_bytes(self) -> bytes:
        return json.dumps(self.schema, separators=(",", ":")).encode()


def _spec(topic: str, schema: dict[str, Any]) -> ChannelSpec:
    return ChannelSpec(topic, str(schema["title"]), schema)


GPS_FIX = _spec("/gps/fix", LOCATION_FIX)
POSE_FIX = _spec("/pose/fix", LOCATION_FIX)
TF = _spec("/tf", FRAME_TRANSFORM)
LOG_CH = _spec("/log", LOG)
#: Every input of the onboard chain, in order, with exact times: what `altar replay` feeds.
CHAIN_INPUT = _spec("/chain/input", _altar("altar.ChainInput", "one input of the onboard chain"))
COMMAND = _spec(
    "/control/command",
    _altar("altar.ChainCommand", "the chain's limited command per cycle, with diagnostics"),
)
ESTIMATE = _spec("/estimator/state", _altar("altar.Estimate", "the estimator's output per cycle"))
EVENT = _spec("/events", _altar("altar.Event", "mode changes, failsafes and alerts"))
MCC = _spec("/mcc/command", _altar("altar.MccCommand", "a request from an MCC and its peer"))
MEAS_BASE = _spec(
    "/measurement/base", _altar("altar.BaseStatus", "battery and IO card statuses, on change")
)
#: Device bytes of one control cycle, every device on one channel (a message each costs the
#: control loop): items [t_s, device, "rx"/"tx", data], NMEA lines as text, PURE as hex.
RAW = _spec("/raw", _altar("altar.RawBytes", "device bytes (gps, compass, base), both ways"))
TRUTH = _spec("/truth/pose", _altar("altar.TruePose", "the simulated world's true pose"))

#: The channels `altar replay` does not need (a file stripped of them must still replay).
DERIVED_TOPICS = frozenset({COMMAND.topic, ESTIMATE.topic, TF.topic, POSE_FIX.topic})
