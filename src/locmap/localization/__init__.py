"""Localization against a known map: EKF/UKF and particle (MCL) filters, with online command calibration."""

from .calibration import CommandCalibration
from .ekf import LandmarkLocalizer, first_fix, pose_from_landmarks, smooth
from .particle import MCL, MCLBelief, kld_size, point_log_likelihood

__all__ = [
    "MCL",
    "CommandCalibration",
    "LandmarkLocalizer",
    "MCLBelief",
    "first_fix",
    "kld_size",
    "point_log_likelihood",
    "pose_from_landmarks",
    "smooth",
]
