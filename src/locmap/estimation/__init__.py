"""Estimators, generic over models: Kalman (standard, Joseph, information form, RTS smoother), EKF (and its
partitioned, in-place form for big states), UKF, particle sets and resampling, histogram (discrete Bayes)
filters, weighted least squares, gating.

The step functions live in their modules (``kalman.update``, ``ekf.update``, ``ukf.update``,
``pf.update``) since they share names; the types are exported here, and ``filters.EKF`` / ``filters.UKF``
wrap the functions in objects. Bring your own model as ``FunctionModel(f=..., h=...)``.

Each module's ``__dir__`` returns its ``__all__``, so ``dir()`` and tab completion list the API alone, not
the names a module imports (``np``, ``cho_factor``, ...). That was chosen over importing helpers under
private names (``import numpy as _np``): two lines per module instead of a rename on every line that uses
numpy; ``help()`` and pdoc follow ``__all__`` already.
"""

from .._lazy import exports

__all__, __getattr__, __dir__ = exports(
    __name__,
    {
        "association": ("association",),
        "ekf": ("ekf", "FunctionModel"),
        "filters": ("filters", "EKF", "UKF"),
        "fusion": ("fusion",),
        "gating": ("gating",),
        "histogram": ("histogram", "Grid as HistogramGrid", "HistogramFilter", "bayes_update"),
        "information": ("information", "InformationBelief"),
        "kalman": ("kalman", "KalmanFilter"),
        "least_squares": ("least_squares", "LeastSquaresResult"),
        "particles": ("particles", "ParticleSet", "resample"),
        "partitioned": ("partitioned",),
        "pf": ("pf",),
        "smoother": ("smoother", "KalmanRun", "rts_smooth", "run_kalman"),
        "ukf": ("ukf", "SigmaParams"),
        "gaussian": ("Gaussian", "UpdateInfo"),
        "jacobians": ("JacobianCheck", "check_jacobians", "numerical_jacobian"),
        "linear_gaussian": ("LinearGaussianModel", "constant_velocity", "simulate"),
    },
)
