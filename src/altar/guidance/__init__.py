"""Guidance laws behind one interface: the worksheets' helmsman, the default, baselines."""

from altar.guidance.base import Command, Controller, Diagnostics, RouteView
from altar.guidance.registry import available_controllers, make_controller

__all__ = [
    "Command",
    "Controller",
    "Diagnostics",
    "RouteView",
    "available_controllers",
    "make_controller",
]
