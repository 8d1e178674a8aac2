"""Figures: trajectories with covariance ellipses, errors with sigma bounds, consistency bands."""

__all__: list[str] = []
