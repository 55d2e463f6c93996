"""ALTAR: Autonomous Line Tracking Agricultural Robot."""

__version__ = "0.1.0"
