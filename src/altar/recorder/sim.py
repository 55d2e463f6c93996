"""`altar sim --record`: the in-process simulation recorded like a robot run, plus the truth."""

from __future__ import annotations

import os
from pathlib import Path

from altar.control.chain import OnboardChain
from altar.geo import LocalFrame
from altar.recorder.chain_tap import RecordingChain, chain_description
from altar.recorder.codec import plain
from altar.recorder.mcap_sink import McapSink
from altar.recorder.recorder import Recorder, Sink
from altar.sim.scenario import Scenario
from altar.vehicle.params import VehicleParams


class SimRecorder:
    """`simulate(..., recorder=SimRecorder(...))`; `close()` when the run is over."""

    def __init__(self, recorder: Recorder, scenario: Scenario) -> None:
        self.recorder = recorder
        self.scenario = scenario

    @property
    def failed(self) -> str | None:
        """Why the file sink stopped (a write error), or None."""
        for sink in self.recorder.sinks:
            if isinstance(sink, McapSink) and sink.stopped is not None:
                return sink.stopped
        return None

    @classmethod
    def to_file(
        cls, path: Path, scenario: Scenario, extra_sinks: tuple[Sink, ...] = ()
    ) -> SimRecorder:
        frame = LocalFrame.at(*scenario.origin)
        sink = McapSink(path, profile="altar-sim")
        return cls(
            Recorder([sink, *extra_sinks], frame, source="sim", gps_from_chain=True), scenario
        )

    def adopt(self, chain: OnboardChain, controller: str, params: VehicleParams) -> OnboardChain:
        rec = self.recorder
        sc = self.scenario
        rec.metadata(
            "altar.run",
            {"source": "sim", "scenario": sc.name, "origin": list(sc.origin), "pid": os.getpid()},
        )
        rec.metadata(
            "altar.chain",
            chain_description(chain, controller, params, self.scenario.configured_antenna_m),
        )
        rec.metadata("altar.scenario", {"scenario": plain(sc)})
        src = Path(sc.source)
        if src.is_file():
            rec.attach(f"scenario/{src.name}", src.read_bytes())
        return RecordingChain.adopt(chain, rec)

    def on_truth(self, t_s: float, *row: float) -> None:
        self.recorder.truth((t_s, *row))

    def close(self) -> None:
        self.recorder.close()
