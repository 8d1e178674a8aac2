"""The result of a snapshot fix, the weighted Gauss-Newton solve that makes one, and the input checks the
positioning methods share."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._checks import as_points, as_vector
from ..errors import GeometryError, InputError
from ..estimation.least_squares import solve
from ..geometry.angles import wrap

__all__ = [
    "Fix",
    "check_beacons",
    "check_distinct",
    "check_spread",
    "condition_number",
    "initial_guess",
    "sigmas",
    "weighted_fix",
]


@dataclass(frozen=True)
class Fix:
    """A snapshot estimate: ``x`` ``(n,)`` (position, pose or position and clock bias, per method), its
    covariance ``cov`` ``(n, n)``, the measurement ``residuals`` z - h(x) ``(k,)``, the Gauss-Newton
    ``iterations`` and whether it ``converged``, and the ``condition`` number of the whitened Jacobian at
    ``x`` (large: the geometry barely supports the fix). ``inliers`` ``(k,)`` marks the measurements used;
    ``sigma_scale`` is the factor the given measurement sigmas were multiplied by (1 unless the method
    estimates it from the residuals), already applied to ``cov``."""

    x: np.ndarray
    cov: np.ndarray
    residuals: np.ndarray
    iterations: int
    converged: bool
    condition: float
    inliers: np.ndarray
    sigma_scale: float = 1.0


def weighted_fix(
    residual, jacobian, x0, sigma, *, angle: int | None = None, loss=None, loss_scale=None, tol, max_iter
) -> Fix:
    """The Fix minimizing sum rho((z_i - h_i(x)) / sigma_i) by Gauss-Newton from ``x0`` ``(n,)``.

    ``residual(x)`` gives z - h(x) ``(k,)``, ``jacobian(x)`` H = dh/dx ``(k, n)``, ``sigma`` ``(k,)`` the
    measurement noise (weights 1 / sigma^2); ``loss``, ``loss_scale``, ``tol``, ``max_iter`` as in
    ``locmap.estimation.least_squares.solve``. The covariance is (H^T R^-1 H)^-1 at the solution, the
    condition number that of the whitened H there; component ``angle`` of the solution is wrapped to
    [-pi, pi). All measurements are marked inliers.
    """
    res = solve(
        residual,
        jacobian,
        x0,
        weights=1.0 / sigma**2,
        loss=loss,
        loss_scale=loss_scale,
        tol=tol,
        max_iter=max_iter,
    )
    x = res.x.copy()
    if angle is not None:
        x[angle] = wrap(x[angle])
    return Fix(
        x,
        res.cov,
        res.residuals,
        res.iterations,
        res.converged,
        condition_number(jacobian(x), sigma),
        np.ones(len(sigma), dtype=bool),
    )


def initial_guess(x0, n: int, default) -> np.ndarray:
    """``x0`` as a float ``(n,)`` array (InputError otherwise), or ``default()`` when it is None."""
    if x0 is None:
        return default()
    x0 = np.asarray(x0, dtype=float)
    if x0.shape != (n,):
        raise InputError(f"x0 must have shape ({n},), got {x0.shape}")
    return x0


def check_beacons(beacons, values, name: str, dims=(2, 3), minimum: int = 1):
    """``beacons`` as ``(M, d)`` with d in ``dims`` and ``values`` (named ``name``) as ``(M,)``; at least
    ``minimum`` beacons (GeometryError otherwise) and no two coincident."""
    b = as_points(beacons, "beacons")
    if b.shape[1] not in dims:
        raise InputError(f"beacons must have shape (M, {' or '.join(map(str, dims))}), got {b.shape}")
    v = as_vector(values, name, b.shape[0])
    if b.shape[0] < minimum:
        raise GeometryError(f"need at least {minimum} beacons, got {b.shape[0]}")
    return b, v


def check_distinct(beacons, tol: float = 1e-9) -> None:
    """GeometryError when two beacons coincide (closer than ``tol`` times the layout's extent)."""
    d = np.linalg.norm(beacons[:, None, :] - beacons[None, :, :], axis=-1)
    extent = max(float(np.max(d)), 1.0)
    i, j = np.triu_indices(len(beacons), 1)
    close = d[i, j] <= tol * extent
    if np.any(close):
        a, b = i[close][0], j[close][0]
        raise GeometryError(f"beacons {a} and {b} coincide")


def check_spread(beacons, dim: int, tol: float = 1e-9) -> None:
    """GeometryError when the beacons span fewer than ``dim`` dimensions (collinear in 2-D, coplanar
    in 3-D) relative to their extent."""
    centred = beacons - beacons.mean(axis=0)
    s = np.linalg.svd(centred, compute_uv=False)
    if s.size < dim or s[0] == 0.0 or s[dim - 1] <= tol * s[0]:
        what = "collinear" if dim == 2 else "coplanar"
        raise GeometryError(f"the {len(beacons)} beacons are {what}: they cannot fix a {dim}-D position")


def sigmas(sigma, k: int, name: str = "sigma") -> np.ndarray:
    """Standard deviations ``(k,)`` from a positive scalar or ``(k,)`` array."""
    s = np.broadcast_to(np.asarray(sigma, dtype=float), (k,)) if np.ndim(sigma) == 0 else sigma
    s = as_vector(s, name, k)
    if not np.all(s > 0.0):
        raise InputError(f"{name} must be positive")
    return s


def condition_number(H, sigma) -> float:
    """Condition number of the whitened Jacobian H / sigma (ratio of extreme singular values)."""
    s = np.linalg.svd(H / sigma[:, None], compute_uv=False)
    return float(s[0] / s[-1]) if s[-1] > 0.0 else float("inf")
