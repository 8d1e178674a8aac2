"""The Rauch-Tung-Striebel smoother over a filtered run, and a linear Kalman run that feeds it.

Index convention, steps k = 0..N-1: ``means_p[k], covs_p[k]`` is the prediction into step k from step k-1
(for k = 0, the prior of x_0, the initial conditions (12.11)); ``means_f[k], covs_f[k]`` is the filtered
belief after the measurement of step k. ``F[k]`` is the transition that made prediction k, from step k-1 to
step k, so ``F[0]`` is never used. This suits the EKF too: pass its per-step Jacobians as ``F`` ``(N, n, n)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._checks import as_matrix, as_noise
from ..errors import InputError
from .gaussian import Gaussian
from .kalman import FORMS, predict_arrays, update_arrays

__all__ = ["KalmanRun", "rts_smooth", "run_kalman"]


def __dir__() -> list[str]:
    """Only the API (``__all__``) for ``dir()`` and tab completion, not the imported names."""
    return list(__all__)


@dataclass(frozen=True)
class KalmanRun:
    """A filtered run in the smoother's index convention (module docstring), plus per-step diagnostics.

    ``means_f``, ``means_p`` are ``(N, n)``; ``covs_f``, ``covs_p`` ``(N, n, n)``; ``nis`` and
    ``log_likelihood`` ``(N,)``, of each step's measurement update.
    """

    means_f: np.ndarray
    covs_f: np.ndarray
    means_p: np.ndarray
    covs_p: np.ndarray
    nis: np.ndarray
    log_likelihood: np.ndarray


def rts_smooth(means_f, covs_f, means_p, covs_p, F) -> tuple[np.ndarray, np.ndarray]:
    """Smoothed means ``(N, n)`` and covariances ``(N, n, n)`` given all N measurements (RTS recursion).

    With the gain C_k = P_f[k] F[k+1]^T P_p[k+1]^-1, backwards from x_s[N-1] = x_f[N-1]:
    x_s[k] = x_f[k] + C_k (x_s[k+1] - x_p[k+1]) and P_s[k] = P_f[k] + C_k (P_s[k+1] - P_p[k+1]) C_k^T.
    ``F`` is ``(n, n)`` for a time-invariant model or ``(N, n, n)`` per step (``F[k]``: step k-1 to k).
    """
    xf, Pf, xp, Pp, Fs = _check_run(means_f, covs_f, means_p, covs_p, F)
    N = xf.shape[0]
    try:
        Ct = np.linalg.solve(Pp[1:], Fs[1:] @ Pf[:-1])
    except np.linalg.LinAlgError:
        raise InputError("a predicted covariance covs_p[k] (k >= 1) is singular") from None
    C = np.swapaxes(Ct, -1, -2)
    xs = xf.copy()
    Ps = Pf.copy()
    for k in range(N - 2, -1, -1):
        xs[k] = xf[k] + C[k] @ (xs[k + 1] - xp[k + 1])
        Ps[k] = Pf[k] + C[k] @ (Ps[k + 1] - Pp[k + 1]) @ Ct[k]
    return xs, 0.5 * (Ps + np.swapaxes(Ps, -1, -2))


def run_kalman(model, zs, belief0: Gaussian, us=None, form: str = "standard") -> KalmanRun:
    """Run the linear Kalman filter (12.5)-(12.11) over measurements ``zs`` ``(N, k)``.

    ``model`` is any object with F, H, Q, R and B (e.g. ``LinearGaussianModel``); ``belief0`` is the prior of
    x_0; ``us`` ``(N - 1, m)``: row k drives the transition from step k to k + 1. The result is ready for
    ``rts_smooth(run.means_f, run.covs_f, run.means_p, run.covs_p, model.F)``.
    """
    if not isinstance(belief0, Gaussian):
        raise InputError(f"belief0 must be a locmap Gaussian, got {type(belief0).__name__}")
    n = belief0.dim
    F = as_matrix(model.F, "model.F", (n, n))
    H = as_matrix(model.H, "model.H", (None, n))
    Q = as_noise(model.Q, "model.Q", n)
    R = as_noise(model.R, "model.R", H.shape[0])
    B = None if model.B is None else as_matrix(model.B, "model.B", (n, None))
    zs = as_matrix(zs, "zs", (None, H.shape[0]))
    N = zs.shape[0]
    if N < 1:
        raise InputError("zs must hold at least one measurement")
    if form not in FORMS:
        raise InputError(f"form must be one of {', '.join(FORMS)}; got {form!r}")
    drive = None
    if us is not None:
        if B is None:
            raise InputError("us was given but the model has no B")
        drive = as_matrix(us, "us", (N - 1, B.shape[1])) @ B.T
    means_f, means_p = np.empty((N, n)), np.empty((N, n))
    covs_f, covs_p = np.empty((N, n, n)), np.empty((N, n, n))
    nis, log_likelihood = np.empty(N), np.empty(N)
    x, P = belief0.mean, belief0.cov
    for k in range(N):
        if k > 0:
            x, P = predict_arrays(x, P, F, Q, None if drive is None else drive[k - 1])
        means_p[k], covs_p[k] = x, P
        x, P, info = update_arrays(x, P, zs[k], H, R, form, None)
        means_f[k], covs_f[k] = x, P
        nis[k], log_likelihood[k] = info.nis, info.log_likelihood
    return KalmanRun(means_f, covs_f, means_p, covs_p, nis, log_likelihood)


def _check_run(means_f, covs_f, means_p, covs_p, F):
    xf = as_matrix(means_f, "means_f")
    N, n = xf.shape
    xp = as_matrix(means_p, "means_p", (N, n))
    Pf = _stack(covs_f, "covs_f", N, n)
    Pp = _stack(covs_p, "covs_p", N, n)
    F = np.asarray(F, dtype=float)
    if F.shape == (n, n):
        F = np.broadcast_to(F, (N, n, n))
    elif F.shape != (N, n, n):
        raise InputError(f"F must have shape ({n}, {n}) or ({N}, {n}, {n}), got {F.shape}")
    if not np.all(np.isfinite(F)):
        raise InputError("F contains NaN or infinite values")
    return xf, Pf, xp, Pp, F


def _stack(value, name: str, N: int, n: int) -> np.ndarray:
    a = np.asarray(value, dtype=float)
    if a.shape != (N, n, n):
        raise InputError(f"{name} must have shape ({N}, {n}, {n}), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise InputError(f"{name} contains NaN or infinite values")
    return a
