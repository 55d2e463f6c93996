"""The recorder queues what happens and encodes it in one go when a chunk closes (its cost):
nothing is lost or reordered, a closed recorder wrote everything, a full disk stops the queue."""

from __future__ import annotations

import errno
import io
import os

from altar.recorder import recorder as recorder_module
from altar.recorder.mcap_sink import McapSink
from altar.recorder.reader import read_log
from altar.recorder.recorder import Recorder


class _Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def test_queued_messages_reach_the_file_in_order_when_the_chunk_closes(tmp_path):
    clock = _Clock()
    path = tmp_path / "q.mcap"
    rec = Recorder([McapSink(path, wall=clock, flush_period_s=0.5)])
    for i in range(10):
        rec.gps_fix(i * 0.05, 57.0 + i * 1e-6, 10.0, 3)
        rec.log(i * 0.05, 20, f"line {i}", "altar.test")
        rec.tick()  # each control cycle's: no chunk due yet, nothing encoded
    assert rec.counts == {} and read_log(path).messages == []
    clock.t = 0.6
    rec.tick()  # a chunk is due: the queue is encoded first, then the chunk closes
    log = read_log(path)
    assert [m.topic for m in log.messages] == ["/gps/fix", "/log"] * 10
    assert [f["latitude"] for f in log.topic("/gps/fix")] == [57.0 + i * 1e-6 for i in range(10)]
    assert [m["message"] for m in log.topic("/log")] == [f"line {i}" for i in range(10)]
    rec.gps_fix(1.0, 58.0, 10.0, 3)
    rec.close()  # what is still queued is written on close
    assert rec.counts["/gps/fix"] == 11
    assert list(read_log(path).topic("/gps/fix"))[-1]["latitude"] == 58.0


def test_a_long_wait_for_a_chunk_still_bounds_the_queue(tmp_path, monkeypatch):
    monkeypatch.setattr(recorder_module, "MAX_PENDING", 50)
    rec = Recorder([McapSink(tmp_path / "b.mcap", wall=_Clock())])  # its clock never moves
    for i in range(200):
        rec.gps_fix(i * 0.05, 57.0, 10.0, 3)
        rec.tick()
    assert len(rec._pending) <= 51 and rec.counts["/gps/fix"] >= 150
    rec.close()


class _FullDisk(io.BytesIO):
    def write(self, data):  # type: ignore[override]
        if self.tell() + len(data) > 3000:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return super().write(data)


def test_after_a_full_disk_nothing_is_encoded_any_more(tmp_path):
    clock = _Clock()
    stops: list[str] = []
    sink = McapSink(
        tmp_path / "f.mcap", opener=lambda p: _FullDisk(), on_stop=stops.append, wall=clock
    )
    rec = Recorder([sink])
    for i in range(400):
        clock.t = i * 0.05
        rec.log(clock.t, 20, "padding " * 8, "altar.test")
        rec.tick()
    assert len(stops) == 1 and sink.stopped is not None
    written = rec.counts["/log"]
    for i in range(400, 500):
        rec.log(i * 0.05, 20, "more", "altar.test")
        rec.tick()
    rec.close()
    assert rec.counts["/log"] == written and rec._pending == []
