"""Localization against a known map: EKF/UKF, particle (MCL) and grid filters."""
