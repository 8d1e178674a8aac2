"""Relative localization: dead reckoning with its covariance, odometry error models and their calibration."""

from .._lazy import exports

__all__, __getattr__, __dir__ = exports(
    __name__,
    {
        "umbmark": ("umbmark",),
        "calibration": ("VelocityCalibration", "apply_velocity_calibration", "calibrate_velocity"),
        "dead_reckoning": ("DeadReckoning", "dead_reckon"),
    },
)
