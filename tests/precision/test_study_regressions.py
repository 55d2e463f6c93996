"""Draws of the public study (seed 12) that failed before the fixes this file names.

Each is replayable as `altar sim --scenario tests/precision/data/study12/draw-N.toml`. They are
not tuned examples: the 1000-draw table in docs/precision.md and the property tests in
test_join.py are what the design is held to; these keep each cause from coming back.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

from altar.sim.metrics import score_scenario
from altar.sim.run import simulate
from altar.sim.scenario import parse_scenario

DATA = Path(__file__).parent / "data" / "study12"

CASES = {
    # On the line facing 66° across: every path crosses it alike; the quickest must win, not
    # the shallowest intercept (a 6° creep back over 7 m).
    115: "equal excursions rank by length",
    # A hairpin between 7–8 m legs: no corner fits, the join needs a bulb turn.
    134: "bulb turn onto a close line",
    # 0.6 m off facing away: a planned crossing 5° clear of 90° ran flatter with an unlearnt
    # skid and counted as acquisition; crossings keep 20° clear.
    261: "crossing margin",
    # 5 cm off facing 80° across: within the metrics' 55 mm the run is joined already.
    302: "acquisition band of the start",
    # Out of mud on a straight the learnt skid stayed confidently wrong (a straight does not
    # show it) and the law, dividing by it, oscillated: the skid's spread grows there.
    590: "skid after mud",
    # Out of a mud patch right after a hairpin at 1.7 m/s: the law sped up to full speed with
    # the heading still off, both wheel pairs at the base's acceleration, so the yaw rate could
    # not change and the heading loop weaved (442 mm); off the path it now speeds up at half.
    121: "speeding up unsettled after mud",
    # Mud ending under a corner: the exit left a 0.16 m error and the same full-speed climb
    # kept it weaving ±0.16 m along the 6.9 m leg.
    410: "speeding up unsettled after a corner",
    # A mud patch under a corner: refused compass and a wide corner; 0x05 before.
    400: "mud under a corner",
    # Compass refused in a mud turn: the skid and heading re-open before the 0.5 s failsafe.
    781: "compass refused in mud",
}


@pytest.mark.parametrize("run", sorted(CASES))
def test_study_draw_joins_and_settles(run: int) -> None:
    path = DATA / f"draw-{run}.toml"
    scenario = parse_scenario(tomllib.loads(path.read_text()), str(path))
    result = simulate(scenario, "default", record_aims=False)
    m = score_scenario(
        result.trajectory, scenario, safety_stop=result.stop_reason is not None
    ).metrics
    assert m["reached"], CASES[run]
    assert not m["safety_stop"], CASES[run]
    assert m["acquire_m"] is not None, CASES[run]
    assert m["settled_max_xte_m"] <= 0.055, (CASES[run], m["settled_max_xte_m"])
    assert m["wheel_reversals"] == 0
