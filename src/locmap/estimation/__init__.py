"""Estimators, generic over models: Kalman (standard, Joseph, information form, RTS smoother), EKF (and its
partitioned, in-place form for big states), UKF, particle sets and resampling, histogram (discrete Bayes)
filters, weighted least squares, gating.

The step functions live in their modules (``kalman.update``, ``ekf.update``, ``ukf.update``) since they share
names; the types are exported here.
"""

from . import (
    association,
    ekf,
    fusion,
    gating,
    histogram,
    information,
    kalman,
    least_squares,
    particles,
    partitioned,
    smoother,
    ukf,
)
from .ekf import FunctionModel
from .gaussian import Gaussian, UpdateInfo
from .histogram import Grid as HistogramGrid
from .histogram import HistogramFilter, bayes_update
from .information import InformationBelief
from .jacobians import JacobianCheck, check_jacobians, numerical_jacobian
from .kalman import KalmanFilter
from .least_squares import LeastSquaresResult
from .linear_gaussian import LinearGaussianModel, constant_velocity, simulate
from .particles import ParticleSet, resample
from .smoother import KalmanRun, rts_smooth, run_kalman
from .ukf import SigmaParams

__all__ = [
    "association",
    "FunctionModel",
    "Gaussian",
    "HistogramFilter",
    "HistogramGrid",
    "InformationBelief",
    "JacobianCheck",
    "KalmanFilter",
    "KalmanRun",
    "LeastSquaresResult",
    "LinearGaussianModel",
    "ParticleSet",
    "SigmaParams",
    "UpdateInfo",
    "bayes_update",
    "check_jacobians",
    "constant_velocity",
    "ekf",
    "fusion",
    "gating",
    "histogram",
    "information",
    "kalman",
    "least_squares",
    "numerical_jacobian",
    "partitioned",
    "particles",
    "resample",
    "rts_smooth",
    "run_kalman",
    "simulate",
    "smoother",
    "ukf",
]
