"""Mahalanobis distance, NIS and NEES, and chi-square gating (the chapter's NIS validation test)."""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from scipy.special import gammaincinv

from ..errors import InputError

__all__ = ["chi2_threshold", "gate", "mahalanobis2", "nees", "nis"]


def __dir__() -> list[str]:
    """Only the API (``__all__``) for ``dir()`` and tab completion, not the imported names."""
    return list(__all__)


def mahalanobis2(e: np.ndarray, S: np.ndarray) -> np.ndarray:
    """Squared Mahalanobis distance e^T S^-1 e, vectorized over leading axes of ``e`` (``(..., k)``)."""
    e = np.asarray(e, dtype=float)
    L = np.linalg.cholesky(S)
    w = np.linalg.solve(L, e.reshape(-1, e.shape[-1]).T)
    return np.sum(w * w, axis=0).reshape(e.shape[:-1])


def nis(innovation: np.ndarray, S: np.ndarray) -> float:
    """Normalized innovation squared nu^T S^-1 nu of one innovation ``(k,)``."""
    return float(mahalanobis2(innovation, S))


def nees(error: np.ndarray, P: np.ndarray) -> float:
    """Normalized estimation error squared e^T P^-1 e of one state error ``(n,)``."""
    return float(mahalanobis2(error, P))


@lru_cache(maxsize=256)
def chi2_threshold(probability: float, dof: int) -> float:
    """The gate: the ``probability`` quantile of chi-square with ``dof`` degrees of freedom."""
    if not 0.0 < probability < 1.0:
        raise InputError(f"gate probability must lie in (0, 1), got {probability}")
    if dof < 1:
        raise InputError(f"degrees of freedom must be at least 1, got {dof}")
    return float(2.0 * gammaincinv(0.5 * dof, probability))  # chi2.ppf, without importing scipy.stats


def gate(d2: float | np.ndarray, dof: int, probability: float) -> bool | np.ndarray:
    """True where a squared Mahalanobis distance lies inside the ``probability`` chi-square gate."""
    return np.asarray(d2) <= chi2_threshold(probability, dof)
