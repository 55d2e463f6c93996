"""`make fuzz`'s harness (bench/fuzz.py) at tiny counts: it runs, passes on this code, and
counts an undeclared exception as a failure (the real figures come from `make fuzz`)."""

from __future__ import annotations

import random
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def fuzz(monkeypatch: pytest.MonkeyPatch) -> Any:
    monkeypatch.syspath_prepend(str(ROOT))
    import bench.fuzz

    return bench.fuzz


def test_quick_run_passes_and_prints_the_tables() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "bench.fuzz", "--quick", "--workers", "1"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stdout + out.stderr
    text = out.stdout
    for title in ("## Decoders", "## Garbage", "## The second client", "## Unauthenticated"):
        assert title in text
    assert "Commands refused: 40/40 (100 %)" in text
    assert "fuzz: all checks passed" in text


def test_an_undeclared_exception_is_a_failure(fuzz: Any, monkeypatch: pytest.MonkeyPatch) -> None:
    def broken(rng: random.Random, n: int, tally: Any) -> None:
        from altar.pure import PureDecodeError

        for i in range(n):
            tally.inputs += 1
            try:
                if i % 3 == 0:
                    raise KeyError("surprise")
                raise PureDecodeError("declared")
            except PureDecodeError:
                tally.declared += 1
            except Exception as e:
                tally.fail(f"{type(e).__name__}: {e}", bytes([i]))

    monkeypatch.setitem(fuzz.TARGETS, "broken", ("PureDecodeError", broken))
    _, tally = fuzz._decoder_job(("broken", 1, 9))
    assert (tally.inputs, tally.declared, tally.failures) == (9, 6, 3)
    assert tally.samples[0] == "KeyError: 'surprise' on input 00"


def test_mutations_stay_bytes_and_reach_every_edit(fuzz: Any) -> None:
    rng = random.Random(5)
    corpus = [bytes(range(20)), b"\x05\x07" + bytes(16)]
    outs = {fuzz.mutate(rng, corpus[0], corpus) for _ in range(500)}
    assert all(isinstance(o, bytes) for o in outs)
    assert len(outs) > 400  # varied
    assert any(len(o) < 20 for o in outs) and any(len(o) > 20 for o in outs)
