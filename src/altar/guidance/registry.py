"""Controllers by name, so `altar sim --controller NAME` and the robot can swap them.

A factory takes the configured vehicle (VehicleParams): every law's speed and yaw-rate caps,
limits and corner planning come from it, never from copied figures.
"""

from __future__ import annotations

from collections.abc import Callable

from altar.guidance.base import Controller
from altar.guidance.default import PrecisionGuidance, PrecisionParams
from altar.guidance.helmsman import Helmsman, HelmsmanParams
from altar.guidance.pure_pursuit import PurePursuit, PurePursuitParams
from altar.guidance.rpp import RegulatedPurePursuit, RppParams
from altar.guidance.stanley import Stanley, StanleyParams
from altar.vehicle.params import ROBUROC4, VehicleParams

ControllerFactory = Callable[[VehicleParams], Controller]


def _precision(vehicle: VehicleParams) -> Controller:
    return PrecisionGuidance(PrecisionParams.for_vehicle(vehicle))


_FACTORIES: dict[str, ControllerFactory] = {
    "helmsman": lambda v: Helmsman(HelmsmanParams.for_vehicle(v)),
    "precision": _precision,
    "pure_pursuit": lambda v: PurePursuit(PurePursuitParams.for_vehicle(v)),
    "stanley": lambda v: Stanley(StanleyParams.for_vehicle(v)),
    "rpp": lambda v: RegulatedPurePursuit(RppParams.for_vehicle(v)),
}
#: Aliases: `default` is the project's best law.
_ALIASES: dict[str, str] = {"default": "precision"}
#: Names ending so selected the pass-through estimator in earlier versions.
_RETIRED_SUFFIX = "-raw"


def register(name: str, factory: ControllerFactory) -> None:
    """Add a controller under a name (later registrations replace earlier ones)."""
    _FACTORIES[name] = factory


def available_controllers() -> list[str]:
    return sorted([*_FACTORIES, *_ALIASES])


def resolve(name: str) -> str:
    """The registered name behind an alias."""
    return _ALIASES.get(name, name)


def make_controller(name: str, params: VehicleParams = ROBUROC4) -> Controller:
    """A fresh controller by name for the configured vehicle (default: the RobuROC4); unknown
    names raise ValueError listing the known ones."""
    factory = _FACTORIES.get(resolve(name))
    if factory is None and name.endswith(_RETIRED_SUFFIX):
        base = name.removesuffix(_RETIRED_SUFFIX)
        raise ValueError(
            f"controller {name!r}: the {_RETIRED_SUFFIX!r} suffix is gone; use {base!r} with "
            'estimator = "passthrough" ([robot] in a scenario, [controller] in robot.toml)'
        )
    if factory is None:
        raise ValueError(
            f"unknown controller {name!r} (known: {', '.join(available_controllers())})"
        )
    return factory(params)
