"""What an estimator needs from a model. Estimators take models as arguments and never import one.

Any object with these methods works; the drives and sensors of ``locmap.models`` implement them.
Batched calls are vectorized over leading axes: ``x`` may be ``(n,)`` or ``(..., n)``.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from ..errors import InputError

__all__ = ["MeasurementModel", "MotionModel", "evaluate_batch", "normalize", "residual"]


def __dir__() -> list[str]:
    """Only the API (``__all__``) for ``dir()`` and tab completion, not the imported names."""
    return list(__all__)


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


def evaluate_batch(fun, X: np.ndarray, shape: tuple[int, ...], what: str, *args) -> np.ndarray:
    """``fun(X, *args)`` on a batch of states ``X (N, n)``, of shape ``(N, *shape)``; a function written for
    one state (its batch call raises or returns another shape) is called on each row ``(n,)`` instead.

    So the UKF's sigma points and a particle filter's particles accept vectorized and one-state functions
    alike. Raises InputError, naming ``what``, when neither call gives the expected shape.
    """
    N = X.shape[0]
    try:
        Y = np.asarray(fun(X, *args), dtype=float)
        if Y.shape == (N, *shape):
            return Y
        batch = f"shape {Y.shape}"
    except (IndexError, TypeError, ValueError) as e:
        batch = f"{type(e).__name__}: {e}"
    rows = [np.asarray(fun(x, *args), dtype=float) for x in X]
    if any(r.shape != shape for r in rows):
        raise InputError(
            f"{what} on a batch ({N}, {X.shape[1]}) gave {batch}, and on one state ({X.shape[1]},) shape "
            f"{rows[0].shape}: expected {(N, *shape)} from a vectorized function or {shape} from one "
            f"written for a single state"
        )
    return np.stack(rows)
