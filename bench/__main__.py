"""Run every benchmark module (bench/bench_*.py), each printing its own tables."""

from __future__ import annotations

import importlib
import pkgutil
import sys
from pathlib import Path


def main() -> int:
    here = Path(__file__).parent
    only = set(sys.argv[1:])
    for info in sorted(pkgutil.iter_modules([str(here)]), key=lambda m: m.name):
        if not info.name.startswith("bench_"):
            continue
        if only and info.name.removeprefix("bench_") not in only and info.name not in only:
            continue
        module = importlib.import_module(f"bench.{info.name}")
        module.main()
        print()
    return 0


if __name__ == "__main__":
    sys.exit(main())
