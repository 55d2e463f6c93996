"""The RobuROC4: parameters, kinematics (worksheet 4.1) and dynamics (4.2–4.4)."""

from altar.vehicle.dynamics import VehicleState, step
from altar.vehicle.kinematics import body_speeds, saturate_wheels, wheel_speeds
from altar.vehicle.params import ROBUROC4, VehicleParams

__all__ = [
    "ROBUROC4",
    "VehicleParams",
    "VehicleState",
    "body_speeds",
    "saturate_wheels",
    "step",
    "wheel_speeds",
]
