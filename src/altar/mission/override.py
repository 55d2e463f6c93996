"""`altar acceptance --override FILE.toml`: truth and configuration keys merged into scenarios.

The file holds any of the scenario tables [sensors], [vehicle] (the truth) and [robot] (what the
robot is configured with). They are deep-merged into each scenario at the TOML level — a table
merges key by key, any other value replaces — and the result is validated by the scenario parser,
so an unknown or bad key is an error naming it before any robot starts. A key cannot be removed.
"""

from __future__ import annotations

import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from altar.sim.scenario import Scenario, parse_scenario

#: The scenario tables an override may hold.
OVERRIDABLE = ("sensors", "vehicle", "robot")


class OverrideError(ValueError):
    """A bad override file, in one line naming the file and the key."""


def read_override(path: str | Path) -> dict[str, Any]:
    """The override file's tables (raises OverrideError)."""
    p = Path(path)
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except OSError as e:
        raise OverrideError(f"{p}: cannot read the file: {e.strerror or e}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise OverrideError(f"{p}: not valid TOML: {e}") from None
    for key, value in data.items():
        if key not in OVERRIDABLE:
            raise OverrideError(
                f"{p}: {key}: only the tables {', '.join(f'[{t}]' for t in OVERRIDABLE)} "
                "can be overridden"
            )
        if not isinstance(value, Mapping):
            raise OverrideError(f"{p}: {key}: must be a table, got {value!r}")
    return data


def deep_merge(base: Mapping[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    """`base` with `over` merged in: tables (in both) recursively, any other value replaced."""
    out = dict(base)
    for key, value in over.items():
        old = out.get(key)
        if isinstance(value, Mapping) and isinstance(old, Mapping):
            out[key] = deep_merge(old, value)
        else:
            out[key] = value
    return out


def apply_override(
    document: Mapping[str, Any], override: Mapping[str, Any], source: str
) -> tuple[dict[str, Any], Scenario]:
    """The merged TOML document and its validated scenario (raises ScenarioError naming the
    key, with `source` as the file)."""
    merged = deep_merge(document, override)
    return merged, parse_scenario(merged, source)
