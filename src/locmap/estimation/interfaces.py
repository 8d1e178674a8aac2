"""What an estimator needs from a model. Estimators take models as arguments and never import one.

Any object with these methods works; the drives and sensors of ``locmap.models`` implement them.
Batched calls are vectorized over leading axes: ``x`` may be ``(n,)`` or ``(..., n)``.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

__all__ = ["MeasurementModel", "MotionModel", "normalize", "residual"]


@runtime_checkable
class MotionModel(Protocol):
    """x_{k+1} = f(x_k, u_k) + noise, with the noise given in input space (covariance of u)."""

    def f(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Next state, same shape as ``x``."""

    def jacobians(self, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(F, G): the Jacobians of f with respect to the state ``(n, n)`` and to the input ``(n, m)``."""


@runtime_checkable
class MeasurementModel(Protocol):
    """z = h(x) + v, v ~ N(0, R)."""

    def h(self, x: np.ndarray) -> np.ndarray:
        """Predicted measurement ``(k,)`` (or ``(..., k)`` for a batch of states)."""

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        """dh/dx at ``x``, ``(k, n)``."""


# Optional, for models whose value and Jacobians share most of their arithmetic (the EKF prefers them):
#   f_and_jacobians(x, u) -> (f(x, u), F, G)   on a MotionModel
#   h_and_jacobian(x) -> (h(x), H)             on a MeasurementModel


def residual(model, z: np.ndarray, zhat: np.ndarray) -> np.ndarray:
    """z - zhat, using the model's own ``residual`` (which wraps angles) when it has one."""
    own = getattr(model, "residual", None)
    return own(z, zhat) if own is not None else z - zhat


def normalize(model, x: np.ndarray) -> np.ndarray:
    """The state after an additive correction, wrapped by the model's ``normalize`` when it has one."""
    own = getattr(model, "normalize", None)
    return own(x) if own is not None else x
