"""Filter objects for filterpy users' habit: ``EKF(model, x0, P0)`` and ``UKF(...)`` with ``.predict()`` and
``.update()``, thin wrappers holding a belief over the functions ``ekf.predict/update`` and
``ukf.predict/update`` (which they call unchanged, so the results are the same to the last bit).

The model is any object with ``f(x, u)`` and/or ``h(x)`` (``locmap.estimation.interfaces``), e.g. a
``FunctionModel``. ``Q`` and ``R`` given here are the defaults of every step; a step may pass its own (and
another measurement model, for a second sensor). For a one-dimensional state or measurement, ``x0``, ``P0``,
``Q``, ``R`` and ``z`` may be numbers. The linear filter's object is ``kalman.KalmanFilter``.
"""

from __future__ import annotations

from functools import partial

import numpy as np

from .._checks import as_noise, as_vector
from ..errors import InputError
from . import ekf, ukf
from .gaussian import Gaussian, UpdateInfo

__all__ = ["EKF", "UKF"]


def __dir__() -> list[str]:
    """Only the API (``__all__``) for ``dir()`` and tab completion, not the imported names."""
    return list(__all__)


class _GaussianFilter:
    """A belief and a model, stepped by a module's ``predict`` and ``update``."""

    def __init__(self, model, x0, P0, Q=None, R=None):
        mean = as_vector(np.reshape(x0, 1) if np.ndim(x0) == 0 else x0, "x0")
        self.model = model
        self.belief = Gaussian(mean, as_noise(P0, "P0", mean.shape[0]))
        self.Q = Q
        self.R = R
        self.info: UpdateInfo | None = None

    @property
    def x(self) -> np.ndarray:
        """The current mean ``(n,)``."""
        return self.belief.mean

    @property
    def P(self) -> np.ndarray:
        """The current covariance ``(n, n)``."""
        return self.belief.cov

    def predict(self, u=None, u_cov=None, Q=None) -> Gaussian:
        """The time update through ``model.f`` with input ``u`` (and its covariance ``u_cov``) and process
        noise ``Q`` (else the constructor's); returns the new belief."""
        self.belief = self._predict(self.belief, self.model, u=u, u_cov=u_cov, Q=self.Q if Q is None else Q)
        return self.belief

    def update(self, z, R=None, model=None, gate: float | None = None) -> UpdateInfo:
        """The measurement update with ``z ~ N(h(x), R)`` (``R`` else the constructor's, ``model`` else the
        filter's); returns the ``UpdateInfo`` (innovation, S, K, NIS, log-likelihood, accepted), also kept
        as ``info``. With ``gate`` a measurement outside the chi-square gate leaves the belief unchanged."""
        R = self.R if R is None else R
        if R is None:
            raise InputError("update needs the measurement noise R: pass R= here or to the constructor")
        self.belief, self.info = self._update(self.belief, z, self.model if model is None else model, R, gate)
        return self.info


class EKF(_GaussianFilter):
    """Extended Kalman filter object over ``ekf.predict`` / ``ekf.update``: F P F^T + G U G^T + Q, then
    (12.26)-(12.30) with H = dh/dx (the model's Jacobians, else central differences). ``form`` is the
    covariance update, "short" or "joseph"."""

    def __init__(self, model, x0, P0, Q=None, R=None, form: str = "short"):
        super().__init__(model, x0, P0, Q, R)
        self._predict = ekf.predict
        self._update = partial(ekf.update, form=form)


class UKF(_GaussianFilter):
    """Unscented Kalman filter object over ``ukf.predict`` / ``ukf.update`` with sigma-point parameters
    ``params`` (``ukf.SigmaParams``). The model may be vectorized or written for one state."""

    def __init__(self, model, x0, P0, Q=None, R=None, params: ukf.SigmaParams | None = None):
        super().__init__(model, x0, P0, Q, R)
        params = ukf.SigmaParams() if params is None else params
        self._predict = partial(ukf.predict, params=params)
        self._update = partial(ukf.update, params=params)
