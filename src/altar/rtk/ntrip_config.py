"""[ntrip] settings (no I/O: robot.toml parsing stays light)."""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path


class NtripSecretError(ValueError):
    """The password file or variable is missing (the message never holds the password)."""


@dataclass(frozen=True, slots=True)
class NtripConfig:
    host: str
    mountpoint: str
    port: int = 2101
    user: str = ""
    password_file: Path | None = None
    password_env: str | None = None
    #: How often the robot's position goes to the caster as GGA (0: never; VRS casters need it).
    gga_interval_s: float = 10.0
    #: Reconnection backoff: doubles from the first to the last (s).
    backoff_initial_s: float = 1.0
    backoff_max_s: float = 30.0
    #: No byte from the caster for this long: the connection is dropped and made again.
    read_timeout_s: float = 15.0

    def __post_init__(self) -> None:
        if not self.host or not self.mountpoint.strip("/"):
            raise ValueError("ntrip needs host and mountpoint")
        if not 0 < self.port <= 65535:
            raise ValueError(f"ntrip port {self.port!r} is not 1..65535")
        if self.password_file is not None and self.password_env is not None:
            raise ValueError("ntrip: give password_file or password_env, not both")
        for name in ("backoff_initial_s", "backoff_max_s", "read_timeout_s"):
            v = getattr(self, name)
            if not (v > 0 and math.isfinite(v)):
                raise ValueError(f"ntrip {name} {v!r} must be > 0 s")
        if not (self.gga_interval_s >= 0 and math.isfinite(self.gga_interval_s)):
            raise ValueError(f"ntrip gga_interval_s {self.gga_interval_s!r} must be ≥ 0 s")

    def password(self) -> str:
        """The password from its file or variable ('' when neither is configured)."""
        if self.password_file is not None:
            try:
                return self.password_file.read_text(encoding="utf-8").strip()
            except OSError as e:
                raise NtripSecretError(
                    f"ntrip password_file {self.password_file}: {e.strerror or e}"
                ) from None
        if self.password_env is not None:
            value = os.environ.get(self.password_env)
            if value is None:
                raise NtripSecretError(f"ntrip password_env {self.password_env} is not set")
            return value
        return ""
