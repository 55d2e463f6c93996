"""Log output of the long-running commands (robot, world): `-v` for info, `-vv` for debug."""

from __future__ import annotations

import logging
import sys


def configure_logging(verbose: int) -> None:
    """Timestamped log lines on stderr: warnings by default, more with each -v."""
    level = logging.DEBUG if verbose > 1 else logging.INFO if verbose else logging.WARNING
    logging.basicConfig(
        level=level, format="%(asctime)s %(levelname)s %(name)s: %(message)s", stream=sys.stderr
    )
