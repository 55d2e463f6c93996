"""The RTCM forwarder: every source's bytes (NTRIP, GPS_RTCM_DATA) framed separately, only
CRC-valid frames written to the GPS receiver's port, parsed by pyrtcm for the log, and their age
tracked (system error 0x0C when they stop)."""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass

from altar.rtk.age import CorrectionMonitor
from altar.rtk.rtcm import RtcmFrame, RtcmFramer

log = logging.getLogger(__name__)

#: No RTCM frame forwarded for this long (robot s): corrections lost, 0x0C.
DEFAULT_TIMEOUT_S = 10.0


@dataclass(slots=True)
class SourceStats:
    frames: int = 0
    bytes_in: int = 0
    crc_failures: int = 0
    unparsed: int = 0


class RtcmForwarder:
    def __init__(
        self,
        clock: Callable[[], float],
        timeout_s: float = DEFAULT_TIMEOUT_S,
        write: Callable[[bytes], None] | None = None,
    ) -> None:
        self.clock = clock
        #: Where frames go: the GPS driver's send, set by the launcher (None: dropped, counted).
        self.write = write
        self.monitor = CorrectionMonitor(timeout_s)
        self._framers: dict[str, RtcmFramer] = {}
        self.stats: dict[str, SourceStats] = {}
        self.unwritten = 0
        self.types_seen: dict[int, int] = {}

    def feed(self, source: str, data: bytes) -> list[RtcmFrame]:
        framer = self._framers.setdefault(source, RtcmFramer())
        st = self.stats.setdefault(source, SourceStats())
        st.bytes_in += len(data)
        before = framer.crc_failures
        frames = framer.feed(data)
        st.crc_failures += framer.crc_failures - before
        now = self.clock()
        for f in frames:
            st.frames += 1
            self._describe(f, st)
            if self.write is None:
                self.unwritten += 1
                continue
            self.write(f.raw)
            self.monitor.on_frame(now)
        return frames

    def _describe(self, f: RtcmFrame, st: SourceStats) -> None:
        from pyrtcm import RTCMReader  # parsing is for the log: a frame it cannot parse still goes

        t = f.message_type
        first = t not in self.types_seen
        self.types_seen[t] = self.types_seen.get(t, 0) + 1
        try:
            msg = RTCMReader.parse(f.raw)
        except Exception:  # pyrtcm raises several types for unknown or odd content
            st.unparsed += 1
            return
        if first:
            log.info("RTCM %s first seen (%d bytes)", getattr(msg, "identity", t), len(f.raw))

    def age_s(self) -> float:
        return self.monitor.age_s(self.clock())

    def flowing(self) -> bool:
        return self.monitor.flowing(self.clock())

    def check_lost(self) -> bool:
        """True once when forwarded corrections stop for the timeout (raise 0x0C)."""
        return self.monitor.check(self.clock())
