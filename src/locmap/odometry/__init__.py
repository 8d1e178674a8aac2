"""Relative localization: dead reckoning with its covariance, odometry error models and their calibration."""

from . import umbmark
from .calibration import VelocityCalibration, apply_velocity_calibration, calibrate_velocity
from .dead_reckoning import DeadReckoning, dead_reckon

__all__ = [
    "DeadReckoning",
    "VelocityCalibration",
    "apply_velocity_calibration",
    "calibrate_velocity",
    "dead_reckon",
    "umbmark",
]
