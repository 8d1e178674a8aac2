"""Scan registration: ICP in 2-D and 3-D (point-to-point, point-to-plane, generalized) with covariance, and
the preprocessing it needs (voxel downsampling, range cropping, normals and covariances)."""

from .icp import BACKENDS, METHODS, Registration, exp_left, icp, log_left, point_jacobians
from .preprocess import (
    crop_range,
    estimate_normals,
    local_covariances,
    plane_covariances,
    scan_points,
    voxel_downsample,
)
from .robust import LOSSES, pair_weights

__all__ = [
    "BACKENDS",
    "LOSSES",
    "METHODS",
    "Registration",
    "crop_range",
    "estimate_normals",
    "exp_left",
    "icp",
    "local_covariances",
    "log_left",
    "pair_weights",
    "plane_covariances",
    "point_jacobians",
    "scan_points",
    "voxel_downsample",
]
