"""Localization against a known map: EKF/UKF and particle (MCL) filters, with online command and sensor
calibration."""

from .calibration import AugmentedStep, CalibratedReading, CommandCalibration, SensorCalibration
from .cooperative import JointFilter, RobotModels
from .ekf import CalibratedLocalizer, LandmarkLocalizer, first_fix, pose_from_landmarks, smooth
from .particle import MCL, MCLBelief, kld_size, point_log_likelihood

__all__ = [
    "MCL",
    "AugmentedStep",
    "CalibratedLocalizer",
    "CalibratedReading",
    "CommandCalibration",
    "JointFilter",
    "LandmarkLocalizer",
    "MCLBelief",
    "RobotModels",
    "SensorCalibration",
    "first_fix",
    "kld_size",
    "point_log_likelihood",
    "pose_from_landmarks",
    "smooth",
]
