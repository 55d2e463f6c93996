"""MAVLink 2 signing: required off loopback, keys and passphrases, 1000 bad frames applied 0
times, a replay refused across a restart, and `altar keys mavlink`."""

from __future__ import annotations

import asyncio
import hashlib
import os
import subprocess
import sys

import pytest
from pymavlink.dialects.v20 import common as mav

from altar.mavlink.config import MavlinkConfig, parse_url, require_signing_for
from altar.mavlink.signing import (
    SigningError,
    SigningState,
    key_from_passphrase,
    read_key,
    timestamp_now,
    write_key,
)

ARM = mav.MAV_CMD_COMPONENT_ARM_DISARM


def test_signing_is_required_off_loopback_unless_insecure(tmp_path):
    lo = MavlinkConfig((parse_url("udpin:127.0.0.1:14550"), parse_url("tcpin:localhost:5760")))
    require_signing_for(lo, insecure=False)
    wide = MavlinkConfig((parse_url("udpin:0.0.0.0:14550"),))
    with pytest.raises(ValueError, match="not loopback"):
        require_signing_for(wide, insecure=False)
    require_signing_for(wide, insecure=True)
    require_signing_for(MavlinkConfig(wide.urls, signing_key_file=tmp_path / "k"), insecure=False)
    for bad in ("udp:1.2.3.4:5", "udpin:host", "udpout:127.0.0.1:0", "tcpin::99999"):
        with pytest.raises(ValueError, match="MAVLink URL"):
            parse_url(bad)


def test_key_file_mode_passphrase_rule_and_refusals(tmp_path):
    assert key_from_passphrase("correct horse") == hashlib.sha256(b"correct horse").digest()
    path = tmp_path / "mavlink.key"
    key = os.urandom(32)
    write_key(path, key)
    assert path.stat().st_mode & 0o777 == 0o600 and read_key(path) == key
    with pytest.raises(SigningError, match="exists"):
        write_key(path, key)
    os.chmod(path, 0o644)
    with pytest.raises(SigningError, match="readable by others"):
        read_key(path)
    (tmp_path / "short").write_text("abcd")
    os.chmod(tmp_path / "short", 0o600)
    with pytest.raises(SigningError, match="32 bytes"):
        read_key(tmp_path / "short")


def test_altar_keys_mavlink_writes_the_passphrase_key_0600(tmp_path):
    path = tmp_path / "k"
    cmd = [sys.executable, "-m", "altar", "keys", "mavlink", str(path), "--passphrase"]
    r = subprocess.run(cmd, input="s3cret\n", capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert read_key(path) == hashlib.sha256(b"s3cret").digest()
    again = subprocess.run(cmd, input="x\n", capture_output=True, text=True, timeout=60)
    assert again.returncode == 2 and "exists" in again.stderr and "Traceback" not in again.stderr


def test_1000_unsigned_or_badly_signed_frames_apply_nothing_and_a_signed_one_does(
    robot_with_mavlink, port_of, gcs_class, tmp_path
):
    key = os.urandom(32)
    write_key(tmp_path / "k", key)
    config = MavlinkConfig(
        (parse_url("udpin:127.0.0.1:0"),), signing_key_file=tmp_path / "k", state_dir=tmp_path
    )

    async def main():
        async with robot_with_mavlink(mavlink=config) as robot:
            port = port_of(robot)
            unsigned = gcs_class(port, sysid=201)
            forger = gcs_class(port, sysid=202, key=os.urandom(32))
            stats = robot.runtime.mavlink.stats
            loop = asyncio.get_running_loop()
            deadline = loop.time() + 60
            for batch in range(20):  # in batches, so the loopback socket buffer never overflows
                for _ in range(25):
                    unsigned.send(
                        mav.MAVLink_command_long_message(1, 1, ARM, 0, 1, 0, 0, 0, 0, 0, 0)
                    )
                    forger.send(mav.MAVLink_command_long_message(1, 1, ARM, 0, 1, 0, 0, 0, 0, 0, 0))
                while loop.time() < deadline and stats.signature_rejected < 50 * (batch + 1):
                    await asyncio.sleep(0.01)
            rejected, applied = stats.signature_rejected, stats.frames_in
            armed = robot.runtime.session.armed
            unsigned._drain()
            forger._drain()
            acks = [m for m in unsigned.seen + forger.seen if m.get_type() == "COMMAND_ACK"]
            good = gcs_class(port, sysid=203, key=key)
            result = await good.command(ARM, 1)
            hb = await good.wait_for("HEARTBEAT")
            signed_reply = good.codec.signing.goodsig_count > 0
            for g in (unsigned, forger, good):
                g.close()
            armed_after = robot.runtime.session.armed
        return rejected, applied, armed, acks, result, hb, signed_reply, armed_after

    rejected, applied, armed, acks, result, hb, signed_reply, armed_after = asyncio.run(main())
    assert rejected == 1000 and applied == 0 and not armed and acks == []
    assert result == mav.MAV_RESULT_ACCEPTED and armed_after
    assert hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED and signed_reply


def test_a_signed_frame_replayed_after_a_restart_is_refused(
    robot_with_mavlink, port_of, gcs_class, tmp_path
):
    key = os.urandom(32)
    write_key(tmp_path / "k", key)
    config = MavlinkConfig(
        (parse_url("udpin:127.0.0.1:0"),), signing_key_file=tmp_path / "k", state_dir=tmp_path
    )

    async def main():
        async with robot_with_mavlink(mavlink=config) as robot:
            g = gcs_class(port_of(robot), key=key)
            recorded = g.send(mav.MAVLink_command_long_message(1, 1, ARM, 0, 1, 0, 0, 0, 0, 0, 0))
            first = await g.wait_for("COMMAND_ACK")
            g.close()
        saved = SigningState.load(tmp_path)
        async with robot_with_mavlink(mavlink=config) as robot:
            attacker = gcs_class(port_of(robot))
            attacker.send_raw(recorded)
            stats = robot.runtime.mavlink.stats
            loop = asyncio.get_running_loop()
            deadline = loop.time() + 5
            while loop.time() < deadline and stats.signature_rejected < 1:
                await asyncio.sleep(0.02)
            armed = robot.runtime.session.armed
            rejected = stats.signature_rejected
            attacker.close()
        return first, saved, armed, rejected

    first, saved, armed, rejected = asyncio.run(main())
    assert first.result == mav.MAV_RESULT_ACCEPTED
    assert saved.timestamp >= timestamp_now(0) and saved.streams  # persisted
    assert rejected == 1 and not armed


def test_robot_toml_mavlink_table(tmp_path):
    from altar.runtime.config import ConfigError, load_robot_config

    base = '[gps]\nport="a"\n[compass]\nport="b"\n[vehicle]\nantenna_m=[0.0, 0.0]\n'
    p = tmp_path / "robot.toml"
    p.write_text(
        base + '[mavlink]\nurls=["udpin:127.0.0.1:14550", "tcpin:127.0.0.1:5760"]\nsysid=7\n'
        'signing_key_file="mavlink.key"\n'
    )
    m = load_robot_config(p).runtime.mavlink
    assert m is not None and [str(u) for u in m.urls] == [
        "udpin:127.0.0.1:14550",
        "tcpin:127.0.0.1:5760",
    ]
    assert m.sysid == 7 and m.signing_key_file == tmp_path / "mavlink.key"
    assert m.state_dir == tmp_path / "."
    for text, needle in (
        ('[mavlink]\nurls=["serial:/dev/x"]\n', "mavlink.urls"),
        ("[mavlink]\nsysid=0\n", "sysid"),
        ("[mavlink]\nport=1\n", "mavlink.port: unknown key"),
    ):
        p.write_text(base + text)
        with pytest.raises(ConfigError, match=needle):
            load_robot_config(p)
