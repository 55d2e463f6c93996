"""MAVLink 2 message signing: the key file, the passphrase rule, the persisted timestamp.

The key is 32 bytes. Ground stations (Mission Planner, QGroundControl) derive it as SHA-256 of a
passphrase; `altar keys mavlink --passphrase` does the same. The key file holds the key as 64 hex
digits, mode 0600.

The signing timestamp (10 µs units since 2015-01-01 UTC) and the last timestamp seen on each
incoming stream are kept in the robot's state directory, so a frame recorded before a restart is
still refused after it (pymavlink accepts a *new* stream only within a minute of our timestamp,
and an old stream only forwards).
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass
from pathlib import Path

KEY_BYTES = 32
#: 2015-01-01T00:00:00Z in Unix seconds: the MAVLink signing epoch.
SIGNING_EPOCH_UNIX_S = 1420070400
TIMESTAMP_FILE = "mavlink-signing.json"


class SigningError(ValueError):
    """A bad key file or passphrase: names the file and the problem."""


def key_from_passphrase(passphrase: str) -> bytes:
    if not passphrase:
        raise SigningError("the passphrase is empty")
    return hashlib.sha256(passphrase.encode("utf-8")).digest()


def write_key(path: Path, key: bytes, *, overwrite: bool = False) -> None:
    """Write the key (hex) with mode 0600, created so; never half a file."""
    if len(key) != KEY_BYTES:
        raise SigningError(f"a signing key is {KEY_BYTES} bytes, got {len(key)}")
    if path.exists() and not overwrite:
        raise SigningError(f"{path} exists (use --force to replace it)")
    tmp = path.with_name(path.name + ".tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    try:
        os.write(fd, (key.hex() + "\n").encode("ascii"))
    finally:
        os.close(fd)
    os.chmod(tmp, 0o600)
    tmp.replace(path)


def read_key(path: Path) -> bytes:
    try:
        text = path.read_text(encoding="ascii").strip()
    except OSError as e:
        raise SigningError(f"{path}: cannot read: {e.strerror or e}") from None
    except UnicodeDecodeError:
        raise SigningError(f"{path}: not a hex key") from None
    try:
        key = bytes.fromhex(text)
    except ValueError:
        raise SigningError(f"{path}: not a hex key") from None
    if len(key) != KEY_BYTES:
        raise SigningError(f"{path}: a signing key is {KEY_BYTES} bytes, got {len(key)}")
    if os.stat(path).st_mode & 0o077:
        raise SigningError(f"{path}: readable by others (chmod 600 it)")
    return key


def timestamp_now(unix_s: float) -> int:
    """The signing timestamp for a Unix time (10 µs units since 2015-01-01 UTC)."""
    return max(0, int((unix_s - SIGNING_EPOCH_UNIX_S) * 100_000))


@dataclass(slots=True)
class SigningState:
    """What is persisted: our timestamp and each stream's last (link_id, sysid, compid)."""

    timestamp: int
    streams: dict[tuple[int, int, int], int]

    @classmethod
    def load(cls, state_dir: Path | None) -> SigningState:
        """The kept state, else its previous good copy (logged), else none yet; SigningError
        naming the file when neither is usable."""
        if state_dir is None:
            return cls(0, {})
        from altar.runtime.state_store import load_with_fallback

        try:
            loaded = load_with_fallback(state_dir / TIMESTAMP_FILE, cls._parse)
        except ValueError as e:
            raise SigningError(f"unreadable signing state: {e}") from None
        return loaded.value if loaded.value is not None else cls(0, {})

    @classmethod
    def _parse(cls, text: str) -> SigningState:
        try:
            data = json.loads(text)
            streams = {
                (int(k[0]), int(k[1]), int(k[2])): int(v) for k, v in data.get("streams", [])
            }
            return cls(int(data["timestamp"]), streams)
        except (ValueError, KeyError, TypeError, IndexError, AttributeError) as e:
            raise SigningError(f"not a signing state: {e!r}") from None

    def save(self, state_dir: Path | None) -> None:
        if state_dir is None:
            return
        from altar.runtime.state_store import atomic_write

        streams = [[list(k), v] for k, v in self.streams.items()]
        data = {"timestamp": self.timestamp, "streams": streams}
        # Atomic and fsynced, the previous copy kept: a crash never leaves half a state file.
        atomic_write(state_dir / TIMESTAMP_FILE, json.dumps(data), mode=0o600)
