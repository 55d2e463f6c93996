"""[mavlink] settings and URLs (no pymavlink import: robot.toml parsing stays light)."""

from __future__ import annotations

import ipaddress
from dataclasses import dataclass
from pathlib import Path

KINDS = ("udpout", "udpin", "tcpin")


@dataclass(frozen=True, slots=True)
class MavlinkUrl:
    kind: str
    host: str
    port: int

    def __str__(self) -> str:
        return f"{self.kind}:{self.host}:{self.port}"

    @property
    def loopback(self) -> bool:
        if self.host == "localhost":
            return True
        try:
            return ipaddress.ip_address(self.host).is_loopback
        except ValueError:
            return False


def parse_url(text: str) -> MavlinkUrl:
    """`KIND:HOST:PORT`; ValueError naming the bad URL."""
    kind, _, rest = text.partition(":")
    host, _, port = rest.rpartition(":")
    if kind not in KINDS or not host or not port.isdigit() or not 0 <= int(port) <= 65535:
        raise ValueError(
            f"MAVLink URL {text!r} is not udpout:HOST:PORT, udpin:HOST:PORT or tcpin:HOST:PORT"
        )
    if kind == "udpout" and int(port) == 0:
        raise ValueError(f"MAVLink URL {text!r}: udpout needs the ground station's port")
    return MavlinkUrl(kind, host, int(port))


@dataclass(frozen=True, slots=True)
class MavlinkConfig:
    """[mavlink] in robot.toml, or `altar robot --mavlink`."""

    urls: tuple[MavlinkUrl, ...] = ()
    sysid: int = 1
    signing_key_file: Path | None = None
    #: Where the signing timestamp is kept across restarts (the robot's state directory).
    state_dir: Path | None = None

    def __post_init__(self) -> None:
        if not 1 <= self.sysid <= 255:
            raise ValueError(f"MAVLink sysid {self.sysid!r} is not in 1..255")


def require_signing_for(config: MavlinkConfig, insecure: bool) -> None:
    """Signing is required on any non-loopback endpoint unless insecure (the rule of TLS)."""
    if config.signing_key_file is not None or insecure:
        return
    for url in config.urls:
        if not url.loopback:
            raise ValueError(
                f"MAVLink endpoint {url} is not loopback: give a signing key "
                "([mavlink] signing_key_file, from `altar keys mavlink`) or --insecure"
            )
