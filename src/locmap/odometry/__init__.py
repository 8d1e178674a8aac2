"""Relative localization: dead reckoning with its covariance, odometry error models and their calibration."""
