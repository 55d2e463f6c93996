"""Controllers by name, so `altar sim --controller NAME` and the robot can swap them."""

from __future__ import annotations

from collections.abc import Callable

from altar.guidance.base import Controller
from altar.guidance.default import PrecisionGuidance
from altar.guidance.helmsman import Helmsman
from altar.guidance.pure_pursuit import PurePursuit
from altar.guidance.rpp import RegulatedPurePursuit
from altar.guidance.stanley import Stanley

_FACTORIES: dict[str, Callable[[], Controller]] = {
    "helmsman": Helmsman,
    "precision": PrecisionGuidance,
    "pure_pursuit": PurePursuit,
    "stanley": Stanley,
    "rpp": RegulatedPurePursuit,
}
#: Aliases: `default` is the project's best law; `default-raw` is the same law, which the
#: simulator feeds the pass-through (raw) measurements (estimation/select.py).
_ALIASES: dict[str, str] = {"default": "precision", "default-raw": "precision"}


def register(name: str, factory: Callable[[], Controller]) -> None:
    """Add a controller under a name (later registrations replace earlier ones)."""
    _FACTORIES[name] = factory


def available_controllers() -> list[str]:
    return sorted([*_FACTORIES, *_ALIASES])


def resolve(name: str) -> str:
    """The registered name behind an alias."""
    return _ALIASES.get(name, name)


def make_controller(name: str) -> Controller:
    """A fresh controller by name; unknown names raise ValueError listing the known ones."""
    factory = _FACTORIES.get(resolve(name))
    if factory is None:
        raise ValueError(
            f"unknown controller {name!r} (known: {', '.join(available_controllers())})"
        )
    return factory()
