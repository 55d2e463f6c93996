"""Which estimator a controller is fed, by name, built from what a robot's configuration holds.

`passthrough` is the worksheets' chain (antenna position and raw compass heading as they come);
`fusion` is the EKF of fusion.py with the configured antenna lever arm. The worksheets' helmsman
keeps its own chain; every other law gets the fusion estimate. The robot's configuration
(`[robot] estimator` in a scenario, `[controller] estimator` in robot.toml) picks either for any
law; it replaced the `-raw` name suffix of earlier versions.
"""

from __future__ import annotations

from collections.abc import Callable

from altar.estimation.estimator import Estimator
from altar.estimation.fusion import FusionEstimator, FusionParams
from altar.estimation.passthrough import PassthroughEstimator
from altar.vehicle.params import VehicleParams

ESTIMATORS = ("fusion", "passthrough")
#: Controllers whose published chain is the pass-through (the worksheets' own).
PASSTHROUGH_CONTROLLERS = frozenset({"helmsman"})

EstimatorFactory = Callable[[VehicleParams], Estimator]


def make_estimator(
    name: str, params: VehicleParams, antenna_m: tuple[float, float] = (0.0, 0.0)
) -> Estimator:
    """An estimator by name; antenna_m is the configured antenna position (x fwd, y left) (m)."""
    if name == "fusion":
        return FusionEstimator(FusionParams(antenna_m=antenna_m, half_track_m=params.half_track_m))
    if name == "passthrough":
        return PassthroughEstimator(params.half_track_m, antenna_m)
    raise ValueError(f"unknown estimator {name!r} (known: {', '.join(ESTIMATORS)})")


def estimator_for_controller(controller: str) -> str:
    """The estimator a controller name runs on by default."""
    if controller in PASSTHROUGH_CONTROLLERS:
        return "passthrough"
    return "fusion"


def estimator_factory(name: str, antenna_m: tuple[float, float]) -> EstimatorFactory:
    """A factory for `simulate(..., estimator_factory=...)`."""
    make_estimator(name, VehicleParams(), antenna_m)  # fail early on a bad name

    def factory(params: VehicleParams) -> Estimator:
        return make_estimator(name, params, antenna_m)

    return factory
