"""Inertial navigation: strapdown mechanization in an ENU frame, alignment, and a GNSS-aided error-state EKF.

``navframe`` (the ENU frame, WGS-84 normal gravity, Earth rate), ``mechanization`` (the strapdown step),
``alignment`` (leveling, gyro bias, heading), ``errorstate`` (the 15-state error model and measurement
models), ``ekf`` (the filter and its RTS smoother), ``aided`` (a run over logged arrays), ``calibration``
(IMU time offset and mounting from the data) and ``simulate`` (a vehicle with an IMU and GNSS).
"""

from .aided import AidedRun, run_aided
from .alignment import (
    Alignment,
    course_at,
    course_over_ground,
    heading_from_yaw,
    level,
    static_alignment,
    stationary,
)
from .ekf import Epoch, GnssIns, ImuNoise, Track
from .mechanization import Block, NavState, strapdown
from .navframe import ENU_TO_NED, NavFrame, normal_gravity

__all__ = [
    "ENU_TO_NED",
    "AidedRun",
    "Alignment",
    "Block",
    "Epoch",
    "GnssIns",
    "ImuNoise",
    "NavFrame",
    "NavState",
    "Track",
    "course_at",
    "course_over_ground",
    "heading_from_yaw",
    "level",
    "normal_gravity",
    "run_aided",
    "static_alignment",
    "stationary",
    "strapdown",
]
