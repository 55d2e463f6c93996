"""The robot's state directory on disk: atomic writes that keep the previous good copy, and reads
that fall back to it (the thin I/O half of `altar.mission.state`).

A write goes to `NAME.tmp`, is fsynced, the current `NAME` is hard-linked to `NAME.prev`, then
`NAME.tmp` is renamed over `NAME` and the directory is fsynced: at every instant `NAME` is either
the old or the new complete file, and `NAME.prev` the one before. A read that finds `NAME`
truncated or garbled (a disk that lied about fsync, a hand edit) takes `NAME.prev` and says why;
with no good copy it raises `StateFileError` naming the file (`altar robot` exits 2).
"""

from __future__ import annotations

import contextlib
import logging
import os
import shutil
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Generic, TypeVar

from altar.mission.state import RobotState, dump_state, parse_state

log = logging.getLogger(__name__)

T = TypeVar("T")

STATE_FILE = "state.json"
CALIBRATION_FILE = "calibration.toml"
LOGS_DIR = "logs"


class StateFileError(ValueError):
    """A state file (and its previous copy) that cannot be used: names the file and why."""


def previous_path(path: Path) -> Path:
    return path.with_name(path.name + ".prev")


def _fsync_dir(directory: Path) -> None:
    with contextlib.suppress(OSError):  # not every filesystem lets a directory be opened
        fd = os.open(directory, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def atomic_write(path: Path, text: str, *, mode: int = 0o644, keep_previous: bool = True) -> None:
    """Replace `path` by `text` atomically (temp, fsync, rename), keeping the old as `.prev`
    (unless `keep_previous` is False: the old one is known bad and `.prev` is the good copy)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, mode)
    try:
        data = text.encode("utf-8")
        while data:
            data = data[os.write(fd, data) :]
        os.fsync(fd)
    finally:
        os.close(fd)
    if keep_previous and path.exists():
        prev = previous_path(path)
        staged = prev.with_name(prev.name + ".tmp")
        with contextlib.suppress(FileNotFoundError):
            staged.unlink()
        try:
            os.link(path, staged)  # the current file stays in place meanwhile
        except OSError:  # a filesystem without hard links
            shutil.copyfile(path, staged)
        os.replace(staged, prev)
    os.replace(tmp, path)
    _fsync_dir(path.parent)


@dataclass(frozen=True, slots=True)
class Loaded(Generic[T]):
    """What a read found: the value (None: no file yet), the file it came from, and, when the
    current file was bad and its previous copy was taken, why."""

    value: T | None
    path: Path | None = None
    fell_back: str | None = None


def load_with_fallback(path: Path, parse: Callable[[str], T]) -> Loaded[T]:
    """Parse `path`, else its previous good copy; StateFileError when neither is usable."""
    prev = previous_path(path)
    if not path.exists() and not prev.exists():
        return Loaded(None)
    try:
        return Loaded(parse(path.read_text(encoding="utf-8")), path)
    except FileNotFoundError:
        why = "missing"
    except (OSError, UnicodeDecodeError, ValueError) as e:
        why = str(getattr(e, "strerror", None) or e)
    if not prev.exists():
        raise StateFileError(f"{path}: {why}; no previous good copy ({prev.name})")
    try:
        value = parse(prev.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as e:
        raise StateFileError(f"{path}: {why}; its previous copy {prev} too: {e}") from None
    log.warning("%s: %s; started from the previous good copy %s", path, why, prev.name)
    return Loaded(value, prev, f"{path.name}: {why}")


class StateStore:
    """`DIR/state.json`: the route, cursor, origin, geofence and parameters (`RobotState`)."""

    def __init__(self, directory: Path) -> None:
        self.directory = directory
        self.path = directory / STATE_FILE
        #: What the current file holds (None: unknown or bad), and whether it is good.
        self._saved: RobotState | None = None
        self._current_good = True
        self.writes = 0

    def load(self) -> Loaded[RobotState]:
        if self.directory.exists() and not self.directory.is_dir():
            raise StateFileError(f"{self.directory}: not a directory")
        loaded = load_with_fallback(self.path, parse_state)
        self._saved = loaded.value if loaded.fell_back is None else None
        self._current_good = loaded.fell_back is None
        return loaded

    def save(self, state: RobotState) -> None:
        """Write the state if it differs from what is on disk (durable when this returns)."""
        if state == self._saved:
            return
        # After a fall-back the current file is the bad one: .prev stays the good copy.
        atomic_write(self.path, dump_state(state), keep_previous=self._current_good)
        self._saved = state
        self._current_good = True
        self.writes += 1
