"""Localization against a known map: EKF/UKF, particle (MCL), grid and range-only filters, cooperative
localization, with online command and sensor calibration."""

from . import grid, range_only
from .calibration import AugmentedStep, CalibratedReading, CommandCalibration, SensorCalibration
from .cooperative import JointFilter, RobotModels
from .ekf import CalibratedLocalizer, LandmarkLocalizer, first_fix, pose_from_landmarks, smooth
from .particle import MCL, CalibratedUnicycle, MCLBelief, kld_size, point_log_likelihood, reading_states

__all__ = [
    "MCL",
    "AugmentedStep",
    "CalibratedLocalizer",
    "CalibratedReading",
    "CalibratedUnicycle",
    "CommandCalibration",
    "JointFilter",
    "LandmarkLocalizer",
    "MCLBelief",
    "RobotModels",
    "SensorCalibration",
    "first_fix",
    "grid",
    "kld_size",
    "point_log_likelihood",
    "pose_from_landmarks",
    "range_only",
    "reading_states",
    "smooth",
]
