"""Localization against a known map: EKF/UKF, particle (MCL), grid and range-only filters, cooperative
localization, with online command and sensor calibration."""

from .._lazy import exports

__all__, __getattr__, __dir__ = exports(
    __name__,
    {
        "grid": ("grid",),
        "range_only": ("range_only",),
        "calibration": ("AugmentedStep", "CalibratedReading", "CommandCalibration", "SensorCalibration"),
        "cooperative": ("JointFilter", "RobotModels"),
        "ekf": ("CalibratedLocalizer", "LandmarkLocalizer", "first_fix", "pose_from_landmarks", "smooth"),
        "particle": ("MCL", "MCLBelief", "kld_size", "uniform_states"),  # the rest: lm.localization.particle
    },
)
