"""The flight recorder (issue 15): every run in MCAP, replayed bit for bit, viewed live.

- `recorder.Recorder` encodes events into channels (schemas.py) for its sinks;
- `mcap_sink.McapSink` writes them with the `mcap` library (crash-safe chunks, rotation, ENOSPC);
- `live.LiveView` serves them with foxglove-sdk's WebSocket server;
- `chain_tap.RecordingChain` reports every input of the onboard chain, `replay` re-feeds them;
- `sim.SimRecorder` and `robot.RobotRecorder` attach it to `altar sim` and `altar robot`;
- `reader`, `logtools`: `altar log info / plot / export`.
"""
