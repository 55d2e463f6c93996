"""Ctrl-C and SIGTERM as an asyncio event: every long-running command stops the same way."""

from __future__ import annotations

import asyncio
import contextlib
import signal


def stop_on_signals(off_main_thread_ok: bool = False) -> asyncio.Event:
    """An event set on SIGINT or SIGTERM in the running loop. Where signals cannot be handled
    (Windows) nothing is installed; off the main thread too if `off_main_thread_ok` (an
    emulator run from a test's thread), else that is the error it is."""
    loop = asyncio.get_running_loop()
    stop = asyncio.Event()
    quiet: tuple[type[Exception], ...] = (NotImplementedError,)
    if off_main_thread_ok:
        quiet = (NotImplementedError, RuntimeError)
    for sig in (signal.SIGINT, signal.SIGTERM):
        with contextlib.suppress(*quiet):
            loop.add_signal_handler(sig, stop.set)
    return stop
