"""Replay is only as faithful as the tap: every way into the onboard chain must be recorded."""

from __future__ import annotations

import inspect

from altar.control.chain import OnboardChain
from altar.recorder.chain_tap import RecordingChain

#: Public members of OnboardChain that are not inputs (properties, queries).
NOT_INPUTS = {"effective_speed_scale", "health"}


def test_every_public_chain_method_is_tapped():
    public = {
        name
        for name, member in inspect.getmembers(OnboardChain)
        if not name.startswith("_") and (inspect.isfunction(member) or isinstance(member, property))
    }
    untapped = {n for n in public - NOT_INPUTS if n not in RecordingChain.__dict__}
    # A new way into the chain (a clock-offset input, say) must be recorded by RecordingChain
    # and re-made by altar.recorder.replay.run_inputs, or replays stop being bit for bit.
    assert not untapped, f"OnboardChain methods not recorded for replay: {sorted(untapped)}"
