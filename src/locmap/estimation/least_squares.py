"""Weighted nonlinear least squares by Gauss-Newton or Levenberg-Marquardt, with robust losses by IRLS.

The problem is min_x 0.5 sum_i rho(e_i), e = L^-1 r(x), where r(x) = z - h(x) are the residuals,
R = L L^T their covariance and rho(e) = e^2 without a robust loss. The Gauss-Newton step solves the weighted
normal equations (H^T R^-1 H) dx = H^T R^-1 (z - h(x)) with H = dh/dx (the lecture's slide prints
y = H^T R (z - h), but the weight is R^-1), and the estimate's covariance at the solution is
P = (H^T R^-1 H)^-1.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._checks import as_covariance, as_vector
from ..errors import GeometryError, InputError
from .jacobians import numerical_jacobian

__all__ = ["LOSSES", "LeastSquaresResult", "METHODS", "solve"]


def __dir__() -> list[str]:
    """Only the API (``__all__``) for ``dir()`` and tab completion, not the imported names."""
    return list(__all__)


METHODS = ("gauss-newton", "levenberg-marquardt")
LOSSES = (None, "huber", "cauchy")
# the scales giving 95 % asymptotic efficiency at the Gaussian, in standard deviations
_DEFAULT_SCALE = {"huber": 1.345, "cauchy": 2.3849}
_RCOND = 1e-10  # singular values below this fraction of the largest count as zero


@dataclass(frozen=True)
class LeastSquaresResult:
    """The solution of a weighted least-squares problem.

    ``x`` the estimate ``(n,)``; ``cov`` its covariance (H^T R^-1 W H)^-1 at ``x`` (W the final robust
    weights, the identity without a loss); ``residuals`` z - h(x) at ``x`` ``(k,)`` (not whitened); ``cost``
    0.5 sum rho(e_i) of the whitened residuals; ``iterations`` the linearizations done; ``converged`` and
    ``status`` (why it stopped).
    """

    x: np.ndarray
    cov: np.ndarray
    residuals: np.ndarray
    cost: float
    iterations: int
    converged: bool
    status: str


def solve(
    residual_fn,
    jacobian_fn,
    x0,
    R=None,
    *,
    weights=None,
    method: str = "gauss-newton",
    loss: str | None = None,
    loss_scale: float | None = None,
    tol: float = 1e-10,
    max_iter: int = 100,
) -> LeastSquaresResult:
    """Minimize the weighted (robust) squared residuals ``residual_fn(x) = z - h(x)`` from ``x0``.

    ``jacobian_fn(x)`` returns H = dh/dx ``(k, n)`` (the measurement Jacobian, minus that of the residuals),
    or None for central differences. The weight is R^-1 for a measurement covariance ``R`` ``(k, k)``, or
    ``weights`` ``(k,)`` (inverse variances), or the identity. ``loss`` "huber" or "cauchy" downweights
    residuals beyond ``loss_scale`` standard deviations (defaults 1.345 and 2.3849) by iteratively reweighted
    least squares. Stops when the step is below ``tol`` (relative to |x|) or the cost changes by less than
    ``tol`` (relative). Raises GeometryError when H (whitened) has rank below n.
    """
    x = as_vector(x0, "x0")
    n = x.shape[0]
    if method not in METHODS:
        raise InputError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    if loss not in LOSSES:
        raise InputError(f"loss must be None, 'huber' or 'cauchy', got {loss!r}")
    scale = _loss_scale(loss, loss_scale)
    if not tol > 0.0:
        raise InputError(f"tol must be positive, got {tol}")
    if int(max_iter) < 1:
        raise InputError(f"max_iter must be at least 1, got {max_iter}")

    r = _residuals(residual_fn, x, None)
    k = r.shape[0]
    whiten = _whitener(R, weights, k)
    if jacobian_fn is None:
        jacobian_fn = lambda xx: -numerical_jacobian(residual_fn, xx)

    e = whiten(r)
    cost = _cost(e, loss, scale)
    lam = 1e-3
    converged, status, iterations = False, f"max_iter ({max_iter}) reached", 0
    while iterations < max_iter:
        iterations += 1
        A, b = _weighted_system(jacobian_fn, x, e, whiten, loss, scale, k, n)
        U, s, Vt = _svd_full_rank(A, n)
        if method == "gauss-newton":
            dx = Vt.T @ ((U.T @ b) / s)
            x_new = x + dx
            r_new = _residuals(residual_fn, x_new, k)
            if not np.all(np.isfinite(r_new)):
                status = "diverged: residuals not finite"
                break
        else:
            while True:
                dx = _damped_step(s, Vt, U.T @ b, lam)
                x_new = x + dx
                r_new = _residuals(residual_fn, x_new, k)
                cost_new = _cost(whiten(r_new), loss, scale) if np.all(np.isfinite(r_new)) else np.inf
                if cost_new <= cost or lam > 1e16:
                    break
                lam *= 10.0
            if cost_new > cost:
                converged, status = True, "converged: no step decreases the cost"
                break
            lam = max(lam / 10.0, 1e-12)
        e_new = whiten(r_new)
        cost_new = _cost(e_new, loss, scale)
        small_step = np.linalg.norm(dx) <= tol * (np.linalg.norm(x) + tol)
        small_change = abs(cost - cost_new) <= tol * max(cost, 1e-300)
        x, r, e, cost = x_new, r_new, e_new, cost_new
        if small_step or small_change:
            converged = True
            status = "converged: step below tol" if small_step else "converged: cost change below tol"
            break

    A, _ = _weighted_system(jacobian_fn, x, e, whiten, loss, scale, k, n)
    _, s, Vt = _svd_full_rank(A, n)
    cov = (Vt.T / s**2) @ Vt
    return LeastSquaresResult(
        x=x,
        cov=0.5 * (cov + cov.T),
        residuals=r,
        cost=float(cost),
        iterations=iterations,
        converged=converged,
        status=status,
    )


def _loss_scale(loss, loss_scale):
    if loss is None:
        return 1.0
    scale = _DEFAULT_SCALE[loss] if loss_scale is None else float(loss_scale)
    if not scale > 0.0:
        raise InputError(f"loss_scale must be positive, got {loss_scale}")
    return scale


def _residuals(residual_fn, x, k):
    r = np.asarray(residual_fn(x), dtype=float)
    if r.ndim != 1 or (k is not None and r.shape[0] != k):
        want = "a 1-D array" if k is None else f"shape ({k},)"
        raise InputError(f"residual_fn must return {want}, got shape {r.shape}")
    if k is None and not np.all(np.isfinite(r)):
        raise InputError("residual_fn returned NaN or infinite values at x0")
    return r


def _whitener(R, weights, k):
    """The map r -> L^-1 r with R = L L^T (or sqrt(weights) * r, or the identity)."""
    if R is not None and weights is not None:
        raise InputError("give either R or weights, not both")
    if R is not None:
        R = as_covariance(R, "R", k)
        try:
            L = np.linalg.cholesky(R)
        except np.linalg.LinAlgError:
            raise InputError("R must be positive definite") from None
        L_inv = np.linalg.inv(L)
        return lambda v: L_inv @ v
    if weights is not None:
        w = as_vector(weights, "weights", k)
        if not np.all(w > 0.0):
            raise InputError("weights must be positive")
        sw = np.sqrt(w)
        return lambda v: (sw * v.T).T
    return lambda v: v


def _weighted_system(jacobian_fn, x, e, whiten, loss, scale, k, n):
    """(A, b) of the linearized problem min |A dx - b|^2, with IRLS weights for a robust loss."""
    H = np.asarray(jacobian_fn(x), dtype=float)
    if H.shape != (k, n):
        raise InputError(f"jacobian_fn must return shape ({k}, {n}), got {H.shape}")
    if not np.all(np.isfinite(H)):
        raise InputError("jacobian_fn returned NaN or infinite values")
    sw = np.sqrt(_irls_weights(e, loss, scale))
    return sw[:, None] * whiten(H), sw * e


def _svd_full_rank(A, n):
    U, s, Vt = np.linalg.svd(A, full_matrices=False)
    rank = int(np.sum(s > _RCOND * s[0])) if s.size and s[0] > 0.0 else 0
    if rank < n:
        raise GeometryError(f"the geometry does not determine the solution: rank {rank} of {n}")
    return U, s, Vt


def _damped_step(s, Vt, Utb, lam):
    """The Levenberg-Marquardt step (A^T A + lam diag(A^T A)) dx = A^T b, from A = U diag(s) Vt."""
    AtA = (Vt.T * s**2) @ Vt
    return np.linalg.solve(AtA + lam * np.diag(np.diag(AtA)), Vt.T @ (s * Utb))


def _cost(e, loss, scale):
    """0.5 sum rho(e_i): rho = e^2, Huber's 2 c |e| - c^2 beyond c, or Cauchy's c^2 log(1 + (e / c)^2)."""
    if loss is None:
        return 0.5 * float(e @ e)
    a = np.abs(e)
    if loss == "huber":
        return 0.5 * float(np.sum(np.where(a <= scale, a * a, 2.0 * scale * a - scale * scale)))
    return 0.5 * float(np.sum(scale * scale * np.log1p((a / scale) ** 2)))


def _irls_weights(e, loss, scale):
    """rho'(e) / (2 e): 1, Huber's min(1, c / |e|) or Cauchy's 1 / (1 + (e / c)^2)."""
    if loss is None:
        return np.ones_like(e)
    a = np.abs(e)
    if loss == "huber":
        return np.minimum(1.0, scale / np.maximum(a, 1e-300))
    return 1.0 / (1.0 + (a / scale) ** 2)
