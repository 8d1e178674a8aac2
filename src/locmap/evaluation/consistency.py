"""Filter consistency: NEES and NIS series, their Monte Carlo averages and the chi-square bounds.

For a consistent filter the normalized estimation error squared e_k^T P_k^-1 e_k (NEES) of an n-state is
chi-square with n degrees of freedom, and the normalized innovation squared nu_k^T S_k^-1 nu_k (NIS) of a
k-dimensional measurement is chi-square with k. The average of R independent runs' values at one epoch is then
chi2(R n) / R, whose two-sided ``probability`` interval is the band the averaged series should stay in
(the chapter's NIS validation test, applied to every epoch).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.special import gammaincinv

from ..errors import InputError
from ..geometry.angles import wrap

__all__ = [
    "ConsistencyReport",
    "average_over_runs",
    "chi2_interval",
    "consistency",
    "fraction_within",
    "nees_series",
    "nis_series",
]


def nees_series(errors, covs, angle_dims=()) -> np.ndarray:
    """NEES e_k^T P_k^-1 e_k per epoch of ``errors (..., N, n)`` (estimate - truth), ``covs (..., N, n, n)``.

    Leading axes (Monte Carlo runs, say) are kept: the result has shape ``errors.shape[:-1]``. Error
    components in ``angle_dims`` [rad] are wrapped to [-pi, pi) first.
    """
    e = np.array(errors, dtype=float)
    if e.ndim < 1:
        raise InputError(f"errors must have shape (..., N, n), got {e.shape}")
    dims = np.atleast_1d(np.asarray(angle_dims, dtype=int))
    if np.any(dims < 0) or np.any(dims >= e.shape[-1]):
        raise InputError(f"angle_dims must index error components in [0, {e.shape[-1]}), got {angle_dims!r}")
    if dims.size:
        e[..., dims] = wrap(e[..., dims])
    return _normalized_squares(e, covs, "errors", "covs")


def nis_series(innovations, S) -> np.ndarray:
    """NIS nu_k^T S_k^-1 nu_k per epoch of ``innovations (..., N, k)``, covariances ``S (..., N, k, k)``.

    Innovations are taken as given (a measurement model's residual wraps its angles).
    """
    return _normalized_squares(np.asarray(innovations, dtype=float), S, "innovations", "S")


def average_over_runs(values) -> np.ndarray:
    """The Monte Carlo average ``(N,)`` of per-run series ``values (runs, N)``."""
    v = _values(values, "values")
    if v.ndim != 2:
        raise InputError(f"values must have shape (runs, N), got {v.shape}")
    return v.mean(axis=0)


def chi2_interval(dof: int, runs: int = 1, probability: float = 0.95) -> tuple[float, float]:
    """Two-sided ``probability`` bounds of the average of ``runs`` independent chi2(dof) values.

    That average is chi2(dof * runs) / runs, so the bounds are its (1 -+ probability) / 2 quantiles.
    """
    _check(dof, runs, probability)
    tail = 0.5 * (1.0 - probability)
    lo, hi = 2.0 * gammaincinv(0.5 * dof * runs, [tail, 1.0 - tail]) / runs  # chi2.ppf, without scipy.stats
    return float(lo), float(hi)


def fraction_within(values, dof: int, probability: float = 0.95, runs: int = 1) -> float:
    """Fraction of the epochs of ``values (N,)`` inside ``chi2_interval(dof, runs, probability)``.

    With ``runs = 1`` these are a single run's per-epoch bounds; a consistent filter has about ``probability``
    of its epochs inside.
    """
    v = _values(values, "values")
    if v.ndim != 1:
        raise InputError(f"values must have shape (N,), got {v.shape}")
    lo, hi = chi2_interval(dof, runs, probability)
    return float(np.mean((v >= lo) & (v <= hi)))


@dataclass(frozen=True)
class ConsistencyReport:
    """The verdict on a NEES or NIS series.

    ``mean`` is the time average of the (run-averaged) series, ``lower`` and ``upper`` the per-epoch
    chi-square bounds, ``fraction_inside`` the fraction of epochs within them, and ``consistent`` whether the
    series passes (see ``consistency``).
    """

    mean: float
    lower: float
    upper: float
    fraction_inside: float
    consistent: bool


def consistency(values, dof: int, runs: int = 1, probability: float = 0.95) -> ConsistencyReport:
    """Test a NEES or NIS series against its chi-square bounds.

    ``values`` is either ``(N,)``, each epoch's value being the average of ``runs`` Monte Carlo runs (1: a
    single run), or ``(runs, N)`` per-run series, averaged here (``runs`` is then read from the shape).
    ``dof`` is the state dimension (NEES) or the measurement dimension (NIS).

    The series is consistent when its time average lies within the per-epoch bounds and at least as many
    epochs lie inside as a consistent filter reaches with ``probability`` (the binomial (1 - probability)
    quantile of N epochs with ``probability`` each, treating epochs as independent). A filter too
    confident (values above the band) or too cautious (below it) fails.
    """
    v = _values(values, "values")
    if v.ndim == 2:
        if runs not in (1, v.shape[0]):
            raise InputError(f"values has {v.shape[0]} runs but runs={runs} was given")
        runs, v = v.shape[0], v.mean(axis=0)
    elif v.ndim != 1:
        raise InputError(f"values must have shape (N,) or (runs, N), got {v.shape}")
    lo, hi = chi2_interval(dof, runs, probability)
    inside = fraction_within(v, dof, probability, runs)
    mean = float(np.mean(v))
    from scipy.stats import binom  # here: scipy.stats takes longer to import than a filter run needs

    needed = binom.ppf(1.0 - probability, v.shape[0], probability)
    ok = bool(lo <= mean <= hi and inside * v.shape[0] >= needed)
    return ConsistencyReport(mean, lo, hi, inside, ok)


def _normalized_squares(e: np.ndarray, C, e_name: str, c_name: str) -> np.ndarray:
    """e^T C^-1 e over matching leading axes, by a batched Cholesky factorization."""
    C = np.asarray(C, dtype=float)
    if e.ndim < 1 or C.shape != e.shape + e.shape[-1:]:
        raise InputError(
            f"{c_name} must have shape {e.shape + e.shape[-1:]} to match {e_name}, got {C.shape}"
        )
    if not (np.all(np.isfinite(e)) and np.all(np.isfinite(C))):
        raise InputError(f"{e_name} or {c_name} contains NaN or infinite values")
    scale = np.maximum(np.max(np.abs(C), axis=(-2, -1), keepdims=True), 1e-300)
    if np.any(np.abs(C - np.swapaxes(C, -1, -2)) > 1e-8 * scale):
        raise InputError(f"{c_name} must be symmetric")
    try:
        L = np.linalg.cholesky(C)
    except np.linalg.LinAlgError:
        bad = np.argwhere(np.linalg.eigvalsh(C)[..., 0] <= 0.0)
        where = f" at index {tuple(int(i) for i in bad[0])}" if bad.size else ""
        raise InputError(f"{c_name} is not positive definite{where}") from None
    w = np.linalg.solve(L, e[..., None])[..., 0]
    return np.sum(w * w, axis=-1)


def _values(values, name: str) -> np.ndarray:
    v = np.asarray(values, dtype=float)
    if v.size == 0 or not np.all(np.isfinite(v)) or np.any(v < 0.0):
        raise InputError(f"{name} must be a non-empty array of finite, non-negative NEES or NIS values")
    return v


def _check(dof: int, runs: int, probability: float) -> None:
    if int(dof) != dof or dof < 1:
        raise InputError(f"dof must be a positive integer, got {dof!r}")
    if int(runs) != runs or runs < 1:
        raise InputError(f"runs must be a positive integer, got {runs!r}")
    if not 0.0 < probability < 1.0:
        raise InputError(f"probability must lie in (0, 1), got {probability}")
