"""Plain-text tables for benchmark results (min / median / max over repeats)."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable, Sequence


def print_table(title: str, header: Sequence[str], rows: Sequence[Sequence[object]]) -> None:
    cells = [[str(h) for h in header]] + [[_fmt(c) for c in row] for row in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(header))]
    print(f"## {title}")
    for n, row in enumerate(cells):
        padded = [
            c.rjust(w) if n and i else c.ljust(w)
            for i, (c, w) in enumerate(zip(row, widths, strict=True))
        ]
        print("| " + " | ".join(padded) + " |")
        if n == 0:
            print("|" + "|".join("-" * (w + 2) for w in widths) + "|")


def _fmt(value: object) -> str:
    if isinstance(value, float):
        if value == 0 or 0.01 <= abs(value) < 1e6:
            return f"{value:.3f}" if abs(value) < 100 else f"{value:.1f}"
        return f"{value:.3g}"
    return str(value)


def repeat(fn: Callable[[], float], repeats: int) -> tuple[float, float, float]:
    """Run fn (which returns one measurement) `repeats` times: (min, median, max)."""
    values = [fn() for _ in range(repeats)]
    return min(values), statistics.median(values), max(values)


def rate(fn: Callable[[], int], repeats: int = 5) -> tuple[float, float, float]:
    """Items per second over repeats: fn does the work and returns how many items it did."""

    def once() -> float:
        t0 = time.perf_counter()
        n = fn()
        return n / (time.perf_counter() - t0)

    return repeat(once, repeats)
