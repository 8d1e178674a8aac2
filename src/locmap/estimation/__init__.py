"""Estimators, generic over models: Kalman (standard, Joseph, information form, RTS smoother), EKF (and its
partitioned, in-place form for big states), UKF, particle sets and resampling, histogram (discrete Bayes)
filters, weighted least squares, gating.

The step functions live in their modules (``kalman.update``, ``ekf.update``, ``ukf.update``) since they share
names; the types are exported here.
"""

from .._lazy import exports

__all__, __getattr__, __dir__ = exports(
    __name__,
    {
        "association": ("association",),
        "ekf": ("ekf", "FunctionModel"),
        "fusion": ("fusion",),
        "gating": ("gating",),
        "histogram": ("histogram", "Grid as HistogramGrid", "HistogramFilter", "bayes_update"),
        "information": ("information", "InformationBelief"),
        "kalman": ("kalman", "KalmanFilter"),
        "least_squares": ("least_squares", "LeastSquaresResult"),
        "particles": ("particles", "ParticleSet", "resample"),
        "partitioned": ("partitioned",),
        "smoother": ("smoother", "KalmanRun", "rts_smooth", "run_kalman"),
        "ukf": ("ukf", "SigmaParams"),
        "gaussian": ("Gaussian", "UpdateInfo"),
        "jacobians": ("JacobianCheck", "check_jacobians", "numerical_jacobian"),
        "linear_gaussian": ("LinearGaussianModel", "constant_velocity", "simulate"),
    },
)
