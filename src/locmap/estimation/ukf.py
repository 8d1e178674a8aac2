"""The unscented Kalman filter: the scaled unscented transform with Van der Merwe's sigma points.

For a belief N(x, P) of dimension L the 2L + 1 sigma points are x and x +- the columns of the Cholesky factor
of (L + lambda) P, lambda = alpha^2 (L + kappa) - L, with mean weights W0 = lambda / (L + lambda),
Wi = 1 / (2 (L + lambda)) and covariance weights W0c = W0 + 1 - alpha^2 + beta, Wic = Wi.

Input-space noise (``u_cov``) is handled by augmenting the state with the input noise w ~ N(0, U): the sigma
points span [x; w] (dimension n + m) and each is propagated as f(x_i, u + w_i), so no Jacobian is needed
anywhere. Angles: means are taken by the model's ``mean(sigmas, weights)`` hook when it has one, else as
y_0 + sum_i W_i d(y_i, y_0) with d the wrapped difference (the measurement model's ``residual``, or the motion
model's ``normalize`` applied to state differences), which averages headings on the circle for spreads
below pi.

A model's ``f``, ``h``, ``residual`` and ``normalize`` may be vectorized (a batch of sigma points ``(N, n)``
in, ``(N, .)`` out, as locmap's models are) or written for one state (``(n,)`` in): when the batch call fails
or returns the wrong shape, the function is called once per sigma point. Noises of dimension one (``Q``,
``R``, ``u_cov``) and one-dimensional ``z`` and ``u`` may be given as numbers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._checks import as_noise
from ..errors import InputError
from .gating import chi2_threshold
from .gaussian import Gaussian, UpdateInfo
from .interfaces import evaluate_batch, normalize, residual

__all__ = ["SigmaParams", "predict", "sigma_points", "update"]


def __dir__() -> list[str]:
    """Only the API (``__all__``) for ``dir()`` and tab completion, not the imported names."""
    return list(__all__)


_LOG_2PI = math.log(2.0 * math.pi)


@dataclass(frozen=True)
class SigmaParams:
    """Parameters of the scaled unscented transform.

    The defaults alpha = 1, beta = 2 (optimal for Gaussians), kappa = 0 put the points at +-sqrt(L) standard
    deviations with non-negative covariance weights, so the transformed covariance stays positive
    semi-definite; a small alpha (e.g. 1e-3) keeps the points closer to the mean at the price of a large
    negative centre weight.
    """

    alpha: float = 1.0
    beta: float = 2.0
    kappa: float = 0.0

    def __post_init__(self):
        if not self.alpha > 0.0:
            raise InputError(f"alpha must be positive, got {self.alpha}")

    def weights(self, L: int) -> tuple[np.ndarray, np.ndarray, float]:
        """(Wm, Wc, L + lambda) for a state of dimension ``L``: mean and covariance weights, ``(2L + 1,)``."""
        lam = self.alpha**2 * (L + self.kappa) - L
        c = L + lam
        if not c > 0.0:
            raise InputError(f"L + lambda = alpha^2 (L + kappa) must be positive, got {c} (check kappa)")
        Wm = np.full(2 * L + 1, 0.5 / c)
        Wc = Wm.copy()
        Wm[0] = lam / c
        Wc[0] = lam / c + 1.0 - self.alpha**2 + self.beta
        return Wm, Wc, c


def sigma_points(mean: np.ndarray, cov: np.ndarray, params: SigmaParams = SigmaParams()):
    """Van der Merwe's scaled sigma points of N(mean, cov).

    Returns (deviations ``(2L+1, L)``, Wm, Wc): the points are ``mean + deviations`` (angles not yet wrapped);
    row 0 is the mean, rows 1..L add and rows L+1..2L subtract the columns of chol((L + lambda) cov).
    """
    L = mean.shape[0]
    Wm, Wc, c = params.weights(L)
    try:
        root = np.linalg.cholesky(c * cov)
    except np.linalg.LinAlgError:
        raise InputError("the covariance is not positive definite: no sigma points") from None
    D = np.zeros((2 * L + 1, L))
    D[1 : L + 1] = root.T
    D[L + 1 :] = -root.T
    return D, Wm, Wc


def predict(
    belief: Gaussian, model, u=None, u_cov=None, Q=None, params: SigmaParams = SigmaParams()
) -> Gaussian:
    """Propagate ``belief`` through x' = f(x, u + w), w ~ N(0, u_cov), by the unscented transform, plus ``Q``.

    Without ``u_cov`` the sigma points span the state alone and ``model.f`` is called once on the batch
    ``(2n+1, n)``; with it they span [x; w] and ``model.f`` is called per point. The mean is wrapped by the
    model's ``normalize``.
    """
    x, P = belief.mean, belief.cov
    n = x.shape[0]
    if u is not None:
        u = np.atleast_1d(np.asarray(u, dtype=float))
    if u_cov is None:
        D, Wm, Wc = sigma_points(x, P, params)
        Y = evaluate_batch(model.f, x + D, (n,), "model.f on the sigma points", u)
    else:
        if u is None:
            raise InputError("u_cov needs the input u")
        m = u.shape[0]
        U = as_noise(u_cov, "u_cov", m)
        Pa = np.zeros((n + m, n + m))
        Pa[:n, :n] = P
        Pa[n:, n:] = U
        D, Wm, Wc = sigma_points(np.concatenate([x, u]), Pa, params)
        Y = np.stack([np.asarray(model.f(x + d[:n], u + d[n:]), dtype=float) for d in D])
        if Y.shape != (D.shape[0], n):
            raise InputError(f"model.f returned shape {Y.shape[1:]} for a state of shape ({n},)")
    own = getattr(model, "normalize", None)
    state_diff = (
        (lambda a, b: a - b)
        if own is None
        else (lambda a, b: evaluate_batch(own, a - b, (n,), "model.normalize"))
    )
    mean = normalize(model, _mean(model, Y, Wm, state_diff))
    dY = state_diff(Y, mean)
    P_new = (dY.T * Wc) @ dY
    if Q is not None:
        P_new += as_noise(Q, "Q", n)
    return Gaussian._trusted(mean, 0.5 * (P_new + P_new.T))


def update(
    belief: Gaussian, z, model, R, gate: float | None = None, params: SigmaParams = SigmaParams()
) -> tuple[Gaussian, UpdateInfo]:
    """Correct ``belief`` with ``z ~ N(h(x), R)`` by the unscented transform of the prior through ``model.h``.

    zhat = mean of h(X_i), S = sum Wc_i dz_i dz_i^T + R, P_xz = sum Wc_i dx_i dz_i^T, K = P_xz S^-1, mean
    x + K nu (wrapped by the model's ``normalize``), covariance P - K S K^T. ``model.h`` is called once on the
    batch of sigma points ``(2n+1, n)``. With ``gate`` a measurement whose NIS exceeds the chi-square gate is
    rejected and the prior returned (``info.accepted`` False).
    """
    x, P = belief.mean, belief.cov
    z = np.atleast_1d(np.asarray(z, dtype=float))
    if z.ndim != 1:
        raise InputError(f"z must be a 1-D array, got shape {z.shape}")
    k = z.shape[0]
    R = as_noise(R, "R", k)
    D, Wm, Wc = sigma_points(x, P, params)
    Z = evaluate_batch(model.h, x + D, (k,), f"model.h on the sigma points (z has {k} components)")
    own = getattr(model, "residual", None)
    meas_diff = (
        (lambda a, b: a - b)
        if own is None
        else (lambda a, b: evaluate_batch(own, a, (k,), "model.residual", b))
    )
    zhat = _mean(model, Z, Wm, meas_diff)
    dZ = meas_diff(Z, zhat)
    S = (dZ.T * Wc) @ dZ + R
    Pxz = (D.T * Wc) @ dZ
    try:
        L = np.linalg.cholesky(S)
    except np.linalg.LinAlgError:
        raise InputError("the innovation covariance S is not positive definite (check R and P)") from None
    S_inv = np.linalg.inv(S)
    K = Pxz @ S_inv
    nu = residual(model, z, zhat)
    nis = float(nu @ S_inv @ nu)
    if not math.isfinite(nis):
        raise InputError("the innovation is not finite (NaN or infinite values in z or the model's h)")
    log_likelihood = -0.5 * (nis + 2.0 * float(np.sum(np.log(np.diag(L)))) + k * _LOG_2PI)
    if gate is not None and nis > chi2_threshold(gate, k):
        return belief, UpdateInfo(nu, S, K, nis, log_likelihood, False)
    P_new = P - K @ S @ K.T
    x_new = normalize(model, x + K @ nu)
    return Gaussian._trusted(x_new, 0.5 * (P_new + P_new.T)), UpdateInfo(nu, S, K, nis, log_likelihood, True)


def _mean(model, Y, Wm, diff):
    """Weighted mean of the rows of ``Y``: the model's ``mean`` hook, else y_0 + sum_i W_i diff(y_i, y_0)."""
    own = getattr(model, "mean", None)
    if own is not None:
        return np.asarray(own(Y, Wm), dtype=float)
    return Y[0] + Wm @ diff(Y, Y[0])
