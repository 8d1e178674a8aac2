"""Localization against a known map: EKF/UKF, particle (MCL), grid and range-only filters, cooperative
localization, with online command and sensor calibration."""

from . import grid, range_only
from .calibration import AugmentedStep, CalibratedReading, CommandCalibration, SensorCalibration
from .cooperative import JointFilter, RobotModels
from .ekf import CalibratedLocalizer, LandmarkLocalizer, first_fix, pose_from_landmarks, smooth
from .particle import (
    MCL,
    CalibratedUnicycle,
    CommandStep,
    MCLBelief,
    ReadingUpdate,
    calibrated_update,
    kernel_jitter,
    kld_size,
    point_log_likelihood,
    propagate_calibration,
    reading_states,
)

__all__ = [
    "MCL",
    "AugmentedStep",
    "CalibratedLocalizer",
    "CalibratedReading",
    "CalibratedUnicycle",
    "CommandCalibration",
    "CommandStep",
    "JointFilter",
    "LandmarkLocalizer",
    "MCLBelief",
    "ReadingUpdate",
    "RobotModels",
    "SensorCalibration",
    "calibrated_update",
    "first_fix",
    "grid",
    "kernel_jitter",
    "kld_size",
    "point_log_likelihood",
    "pose_from_landmarks",
    "propagate_calibration",
    "range_only",
    "reading_states",
    "smooth",
]
