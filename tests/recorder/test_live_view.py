"""`--foxglove`: the recording's channels served live over Foxglove's WebSocket protocol."""

from __future__ import annotations

import argparse
import asyncio
import json
import struct
from pathlib import Path

import pytest
import websockets

from altar.cli.robot_cmd import record_options
from altar.recorder.live import LiveView, check_live_policy, parse_live_address
from altar.recorder.recorder import Recorder


def test_a_foxglove_client_receives_location_fixes_live():
    view = LiveView("127.0.0.1", 0)
    rec = Recorder([view])

    async def client():
        uri = f"ws://127.0.0.1:{view.port}"
        async with websockets.connect(uri, subprotocols=["foxglove.sdk.v1"]) as ws:
            channels = {}
            for _ in range(20):  # serverInfo, then the advertisements
                msg = json.loads(await asyncio.wait_for(ws.recv(), 5))
                if msg["op"] == "advertise":
                    channels.update({c["topic"]: c for c in msg["channels"]})
                if "/gps/fix" in channels:
                    break
            fix = channels["/gps/fix"]
            assert fix["schemaName"] == "foxglove.LocationFix" and fix["encoding"] == "json"
            await ws.send(
                json.dumps(
                    {"op": "subscribe", "subscriptions": [{"id": 7, "channelId": fix["id"]}]}
                )
            )
            for _ in range(200):  # the robot keeps publishing; take the first that arrives
                rec.gps_fix(1.0, 57.0147, 9.986, 3)
                rec.tick()  # the control cycle's: queued messages go out to live clients
                try:
                    data = await asyncio.wait_for(ws.recv(), 0.05)
                except TimeoutError:
                    continue
                if isinstance(data, bytes) and data[0] == 0x01:
                    sub_id, _t = struct.unpack_from("<IQ", data, 1)
                    return sub_id, json.loads(data[13:])
            return None

    try:
        rec.gps_fix(0.0, 57.0, 9.9, 3)  # advertises the channel before anyone listens
        rec.tick()
        got = asyncio.run(client())
    finally:
        rec.close()
    assert got is not None
    sub_id, payload = got
    assert sub_id == 7 and payload["latitude"] == 57.0147
    assert len(payload["position_covariance"]) == 9


def test_off_loopback_follows_the_dashboard_rule():
    assert parse_live_address(None) == ("127.0.0.1", 8765)
    assert parse_live_address(":9000") == ("127.0.0.1", 9000)
    assert parse_live_address("0.0.0.0:9000") == ("0.0.0.0", 9000)
    with pytest.raises(ValueError, match="HOST:PORT"):
        parse_live_address("host:port")
    check_live_policy("127.0.0.1", insecure=False)
    with pytest.raises(ValueError, match="--insecure"):
        check_live_policy("0.0.0.0", insecure=False)
    check_live_policy("0.0.0.0", insecure=True)


def _args(**kw):
    base = dict(
        foxglove=None,
        insecure=False,
        no_record=False,
        record=None,
        record_max_mb=None,
        record_keep=None,
        state_dir=None,
    )
    return argparse.Namespace(**{**base, **kw})


def test_hardware_records_by_default_into_logs_rotated(tmp_path):
    cfg = tmp_path / "robot.toml"
    cfg.write_text('[ntrip]\npassword = "x"\n', encoding="utf-8")
    opts = record_options(_args(), cfg)
    assert opts.directory == tmp_path / "logs" and opts.path is None
    assert opts.max_mb == 100.0 and opts.keep == 20
    assert opts.config_text is not None
    assert record_options(_args(no_record=True), cfg) is None
    opts = record_options(_args(record_max_mb=5.0, record_keep=3), cfg)
    assert (opts.max_mb, opts.keep) == (5.0, 3)
    state = record_options(_args(state_dir=str(tmp_path / "state")), cfg)
    assert state.directory == tmp_path / "state" / "logs"
    # Without --config nothing is recorded unless asked.
    assert record_options(_args(), None) is None
    one = record_options(_args(record=str(tmp_path / "a.mcap")), None)
    assert one.path == Path(tmp_path / "a.mcap") and one.max_mb is None
    with pytest.raises(ValueError, match="need a recording"):
        record_options(_args(record_keep=3), None)
    with pytest.raises(ValueError, match=r"\.mcap"):
        record_options(_args(record=str(tmp_path / "a.txt")), None)
    with pytest.raises(ValueError, match="--insecure"):
        record_options(_args(foxglove="0.0.0.0:8765"), None)


def test_the_default_file_name_is_utc_basic_and_pid(tmp_path):
    import os
    import re

    from altar.recorder.robot import unique_log_name

    name = unique_log_name(tmp_path)
    assert re.fullmatch(rf"\d{{8}}T\d{{6}}Z-{os.getpid()}\.mcap", name)
    (tmp_path / name).touch()
    assert unique_log_name(tmp_path) != name
