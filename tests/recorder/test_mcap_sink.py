"""The file side: chunks closed on the wall clock, a full disk, rotation, a SIGKILLed writer."""

from __future__ import annotations

import errno
import io
import os
import signal
import subprocess
import sys
import textwrap
import time

from altar.recorder import schemas as ch
from altar.recorder.mcap_sink import McapSink, Rotation
from altar.recorder.reader import read_log


class _Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


class _FullDisk(io.BytesIO):
    """A file that takes `room` bytes, then fails like a full disk."""

    def __init__(self, room: int) -> None:
        super().__init__()
        self.room = room

    def write(self, data):  # type: ignore[override]
        if self.tell() + len(data) > self.room:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return super().write(data)


def test_chunks_reach_the_disk_within_the_flush_period(tmp_path):
    clock = _Clock()
    path = tmp_path / "live.mcap"
    sink = McapSink(path, flush_period_s=0.5, wall=clock)
    for i in range(10):
        sink.write(ch.LOG_CH, i, b'{"i":%d}' % i)
    assert read_log(path).messages == []  # still in the open chunk
    clock.t = 0.6
    sink.tick()  # the control cycle's tick closes the overdue chunk
    log = read_log(path)
    assert [m.json()["i"] for m in log.messages] == list(range(10))
    assert log.truncated  # no summary yet: read as a file cut short would be
    sink.close()
    assert not read_log(path).truncated


def test_a_full_disk_stops_the_recording_once_and_later_writes_are_harmless(tmp_path):
    stops: list[str] = []
    clock = _Clock()
    sink = McapSink(
        tmp_path / "full.mcap",
        opener=lambda p: _FullDisk(4000),
        on_stop=stops.append,
        wall=clock,
        flush_period_s=0.1,
    )
    for i in range(2000):
        clock.t = i * 0.01
        sink.write(ch.LOG_CH, i, b'{"message":"%d padding padding padding"}' % i)
        sink.tick()
    sink.close()
    assert len(stops) == 1 and "I/O error" in stops[0]  # what foxglove-sdk says of ENOSPC
    assert sink.stopped == stops[0]


def test_rotation_starts_new_files_repeats_the_configuration_and_keeps_n(tmp_path):
    names = iter(f"part{i:02d}.mcap" for i in range(1, 100))
    clock = _Clock()
    sink = McapSink(
        tmp_path / "part00.mcap",
        rotation=Rotation(tmp_path, lambda: next(names), max_bytes=20_000, keep=3),
        wall=clock,
        flush_period_s=0.1,
    )
    sink.add_metadata("altar.chain", {"controller": '"default"'})
    for i in range(3000):
        clock.t = i * 0.01
        sink.write(ch.LOG_CH, i, os.urandom(30).hex().encode().join([b'{"x":"', b'"}']))
        sink.tick()  # the control cycle's
    sink.close()
    assert len(sink.paths) > 4
    left = sorted(p.name for p in tmp_path.glob("*.mcap"))
    assert left == [p.name for p in sink.paths[-3:]]  # the newest three
    for p in sink.paths[-3:]:
        log = read_log(p)
        assert log.meta("altar.chain") == {"controller": "default"} and log.messages


_WRITER = textwrap.dedent(
    """
    import json, sys, time
    from pathlib import Path
    from altar.recorder import schemas as ch
    from altar.recorder.mcap_sink import McapSink
    sink = McapSink(Path(sys.argv[1]))
    n = 0
    while True:  # a robot: a message every 10 ms, a tick each cycle, until killed
        sink.write(ch.LOG_CH, n, json.dumps({"n": n, "wall": time.time()}).encode())
        sink.tick()
        n += 1
        if n == 50:
            print("running", flush=True)
        time.sleep(0.01)
    """
)


def test_a_sigkilled_recording_is_readable_up_to_a_second_before_the_kill(tmp_path):
    path = tmp_path / "killed.mcap"
    proc = subprocess.Popen(
        [sys.executable, "-c", _WRITER, str(path)], stdout=subprocess.PIPE, text=True
    )
    try:
        assert proc.stdout is not None and proc.stdout.readline().strip() == "running"
        time.sleep(2.0)
        killed_at = time.time()
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)
    log = read_log(path)
    assert log.truncated
    wall = [m.json()["wall"] for m in log.messages]
    assert wall == sorted(wall) and len(wall) > 50
    assert wall[-1] >= killed_at - 1.0
