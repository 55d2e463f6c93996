"""Estimation: measurements, the pose estimate, magnetometer heading and calibration, fusion.

Submodules are imported directly (nothing heavy is imported here).
"""
