"""`--foxglove [HOST:PORT]`: the recording's channels served live by foxglove-sdk's WebSocket
server, for Foxglove or Lichtblick ("Open connection" → Foxglove WebSocket → ws://HOST:PORT).

The server is read-only (no client publishing, parameters or services are advertised). It binds
127.0.0.1 by default; another address follows the dashboard's rule (docs/dashboard.md): refused
unless `--insecure`, since anyone who can reach it sees where the robot is.
"""

from __future__ import annotations

import logging

import foxglove
from foxglove import Context

from altar.recorder.mcap_sink import Channels
from altar.recorder.schemas import ChannelSpec
from altar.tls import is_loopback

log = logging.getLogger(__name__)

DEFAULT_PORT = 8765


def parse_live_address(text: str | None) -> tuple[str, int]:
    """`HOST:PORT`, `:PORT` or `HOST`; missing parts are 127.0.0.1 and 8765. ValueError if bad."""
    if not text:
        return "127.0.0.1", DEFAULT_PORT
    host, sep, port = text.rpartition(":")
    if not sep:
        host, port = text, str(DEFAULT_PORT)
    if not port.isdigit() or not 0 <= int(port) <= 65535:
        raise ValueError(f"--foxglove {text!r} is not HOST:PORT")
    return host or "127.0.0.1", int(port)


def check_live_policy(host: str, insecure: bool) -> None:
    if not (is_loopback(host) or insecure):
        raise ValueError(
            f"--foxglove {host}: the live view has no login, so anyone who can reach that "
            "address sees the robot; serve it on 127.0.0.1 (and tunnel it, e.g. ssh -L) or "
            "pass --insecure"
        )


class LiveView:
    """A recorder sink: foxglove-sdk's WebSocket server on the recording's context. It sends a
    channel's messages only to clients subscribed to it."""

    def __init__(
        self, host: str = "127.0.0.1", port: int = DEFAULT_PORT, context: Context | None = None
    ) -> None:
        # On the recorder's context the messages arrive through its channels; alone, own ones.
        self.context = context if context is not None else Context()
        self.channels = Channels(self.context) if context is None else None
        try:
            self.server = foxglove.start_server(
                name="ALTAR robot", host=host, port=port, context=self.context
            )
        except RuntimeError as e:  # FoxgloveError: the port is taken, the host unknown
            raise ValueError(f"--foxglove {host}:{port}: {e}") from None
        self.host = host
        self.port = int(self.server.port)
        log.info("Foxglove live view on ws://%s:%d", host, self.port)

    def write(self, spec: ChannelSpec, log_time_ns: int, data: bytes) -> None:
        if self.channels is not None:
            self.channels.log(spec, log_time_ns, data)

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        """Live clients get no file metadata."""

    def add_attachment(self, name: str, media_type: str, data: bytes) -> None:
        """Live clients get no attachments."""

    def due(self) -> bool:
        """Always: live clients get each control cycle's messages in that cycle."""
        return True

    def tick(self) -> None:
        """Nothing buffered here: the SDK sends as messages are logged."""

    def close(self) -> None:
        self.server.stop()
