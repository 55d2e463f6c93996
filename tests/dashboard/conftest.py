"""Browser availability for the dashboard's browser tests.

They drive Debian's chromium (`make browser` installs it when run as root with apt) through
Playwright's Python package. Without a browser they skip and say why; under CI=true a missing
browser is a failure, so CI cannot go green without running them.
"""

from __future__ import annotations

import importlib.util
import os
from pathlib import Path

import pytest

CHROMIUM = Path(os.environ.get("ALTAR_CHROMIUM", "/usr/bin/chromium"))
ARTIFACTS = Path(__file__).resolve().parents[2] / "out" / "test-artifacts"


@pytest.fixture
def chromium() -> Path:
    reason = None
    if importlib.util.find_spec("playwright") is None:
        reason = "Playwright's Python package is not installed (make venv)"
    elif not os.access(CHROMIUM, os.X_OK):
        reason = f"no browser at {CHROMIUM} (make browser installs Debian's chromium as root)"
    if reason is not None:
        if os.environ.get("CI") == "true":
            pytest.fail(f"{reason}; under CI=true the browser tests must run")
        pytest.skip(reason)
    return CHROMIUM


@pytest.fixture
def artifacts() -> Path:
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    return ARTIFACTS
