"""Run the dashboard app under uvicorn and say where it listens once it does."""

from __future__ import annotations

import asyncio
import contextlib
import signal
import socket
from collections.abc import Callable, Iterator

import uvicorn

from altar.dashboard.app import Dashboard, create_app


def parse_hostport(text: str, what: str) -> tuple[str, int]:
    """`HOST:PORT` (IPv6 in brackets) → (host, port); ValueError naming `what` otherwise."""
    host, sep, port = text.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 <= int(port) <= 65535:
        raise ValueError(f"{what} {text!r} is not HOST:PORT")
    return host.strip("[]"), int(port)


def parse_latlon(text: str, what: str) -> tuple[float, float]:
    try:
        lat, lon = (float(v) for v in text.split(","))
    except ValueError:
        raise ValueError(f"{what} {text!r} is not LAT,LON") from None
    if not (-80.0 <= lat <= 84.0 and -180.0 <= lon <= 180.0):
        raise ValueError(f"{what} {text!r} is outside lat [-80, 84], lon [-180, 180]")
    return lat, lon


class _Server(uvicorn.Server):
    """uvicorn's server, except that Ctrl-C / SIGTERM only make it stop: uvicorn re-raises the
    signal once it is done, which would kill the process before the caller's cleanup (the demo's
    robot process) ran."""

    @contextlib.contextmanager
    def capture_signals(self) -> Iterator[None]:
        loop = asyncio.get_running_loop()
        installed = []
        for sig in (signal.SIGINT, signal.SIGTERM):
            try:
                loop.add_signal_handler(sig, self._on_signal, sig)
                installed.append(sig)
            except (NotImplementedError, RuntimeError, ValueError):
                pass  # not the main thread, or no signals here
        try:
            yield
        finally:
            for sig in installed:
                loop.remove_signal_handler(sig)

    def _on_signal(self, sig: int) -> None:
        if self.should_exit and sig == signal.SIGINT:
            self.force_exit = True  # a second Ctrl-C: do not wait for open connections
        self.should_exit = True


async def serve(
    dashboard: Dashboard,
    host: str,
    port: int,
    on_ready: Callable[[str], None],
    *,
    log_level: str = "warning",
) -> int:
    """Serve until Ctrl-C / SIGTERM (or cancellation); `on_ready(url)` once the port is bound.

    OSError when the address cannot be bound (the message names it).
    """
    # Bind here rather than in uvicorn, which exits the process when it cannot.
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.bind((host, port))
    except OSError as e:
        sock.close()
        raise OSError(f"cannot listen on {host}:{port}: {e.strerror or e}") from None
    config = uvicorn.Config(
        create_app(dashboard),
        host=host,
        port=port,
        log_level=log_level,
        access_log=False,
        timeout_graceful_shutdown=1,
        ws_per_message_deflate=False,
    )
    server = _Server(config)
    task = asyncio.create_task(server.serve(sockets=[sock]))
    while not server.started:
        if task.done():
            with contextlib.suppress(BaseException):
                task.result()
            return 1
        await asyncio.sleep(0.02)
    bound = sock.getsockname()
    shown = f"[{bound[0]}]" if ":" in bound[0] else bound[0]
    on_ready(f"http://{shown}:{bound[1]}/")
    try:
        await task
    except asyncio.CancelledError:
        server.should_exit = True
        with contextlib.suppress(BaseException):
            await task
        raise
    return 0
