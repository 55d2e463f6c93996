"""The MAVLink test helpers, shared (the ground station and the robot with an endpoint)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

_spec = importlib.util.spec_from_file_location(
    "altar_mavlink_test_helpers", Path(__file__).parents[1] / "mavlink" / "conftest.py"
)
assert _spec is not None and _spec.loader is not None
_helpers = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_helpers)

Gcs = _helpers.Gcs
mavlink_robot = _helpers.mavlink_robot
mavlink_port = _helpers.mavlink_port
