"""``multilaterate``'s weighted least squares for many epochs at once: rho = |R(tau) s - p| + c b per epoch.

Epochs ``(N,)`` by satellite slots ``(K,)``, NaN where an epoch has no pseudorange in a slot; a ragged stream
(``Stream.offsets``) becomes such arrays with ``dense``. Each epoch is solved by Gauss-Newton on its own
weighted normal equations (H^T W H) dx = H^T W (z - h(x)), all epochs stacked ``(N, 4, 4)`` and iterated
together until every step is under 0.1 mm; the covariance is (H^T W H)^-1 at the solution. The satellites are
Sagnac-rotated by omega_E tau (``locmap.positioning.spp.earth_rotated``'s correction). Epochs with fewer than
4 pseudoranges, or whose geometry is singular, are NaN.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from .ephemeris import C_LIGHT, OMEGA_E_GPS

__all__ = ["BatchSolution", "dense", "earth_rotated_batch", "gauss_newton_batch", "multilaterate_batch"]

_GN_ITERATIONS = 12
_GN_TOL = 1e-4  # [m] step below which an epoch's Gauss-Newton has converged


@dataclass(frozen=True)
class BatchSolution:
    """``x`` ``(N, 4)`` = [x, y, z, c b] [m ECEF; m] and ``cov`` ``(N, 4, 4)`` per epoch, NaN where unsolved;
    ``residuals`` z - h(x) ``(N, K)`` (NaN where no pseudorange)."""

    x: np.ndarray
    cov: np.ndarray
    residuals: np.ndarray


def multilaterate_batch(satellites, pseudoranges, sigma, x0=None) -> BatchSolution:
    """Weighted least-squares fixes of N epochs from ``satellites`` ``(N, K, 3)`` [m ECEF at transmission],
    ``pseudoranges`` ``(N, K)`` [m] and their sigmas ``(N, K)`` [m] (NaN: absent); ``x0`` ``(N, 4)`` the
    start (default the Earth's centre with zero bias)."""
    s = np.asarray(satellites, dtype=float)
    rho = np.asarray(pseudoranges, dtype=float)
    sig = np.asarray(sigma, dtype=float)
    if s.ndim != 3 or s.shape[2] != 3 or rho.shape != s.shape[:2] or sig.shape != rho.shape:
        raise InputError(
            f"satellites must be (N, K, 3) with pseudoranges and sigma (N, K); got {s.shape}, {rho.shape}, "
            f"{sig.shape}"
        )
    used = np.isfinite(rho) & np.isfinite(sig) & np.all(np.isfinite(s), axis=2)
    if np.any(used & ~(sig > 0.0)):
        raise InputError("sigma must be positive")
    n = len(rho)
    x0 = np.zeros((n, 4)) if x0 is None else np.asarray(x0, dtype=float)
    if x0.shape != (n, 4):
        raise InputError(f"x0 must have shape ({n}, 4), got {x0.shape}")
    x, cov = gauss_newton_batch(s, rho, np.where(used, sig, 1.0), used, x0)
    bad = (used.sum(axis=1) < 4) | ~np.all(np.isfinite(cov), axis=(1, 2))
    x[bad], cov[bad] = np.nan, np.nan
    r = np.linalg.norm(earth_rotated_batch(s, x[:, :3]) - x[:, None, :3], axis=2)
    return BatchSolution(x, cov, np.where(used, rho - r - x[:, 3:4], np.nan))


def gauss_newton_batch(sxyz, rho, sig, used, x):
    """Per-epoch weighted Gauss-Newton on rho = |R(tau) s - p| + c b over the ``used`` ``(N, K)`` slots from
    ``x`` ``(N, 4)``: the fixes ``(N, 4)`` and (H^T W H)^-1 ``(N, 4, 4)`` (the identity's inverse where an
    epoch's normal matrix is singular)."""
    w = np.where(used, 1.0 / sig**2, 0.0)
    rho = np.where(used, rho, 0.0)
    x = x.copy()
    A = np.tile(np.eye(4), (len(x), 1, 1))
    for _ in range(_GN_ITERATIONS):
        d = earth_rotated_batch(sxyz, x[:, :3]) - x[:, None, :3]
        r = np.linalg.norm(np.nan_to_num(d), axis=2)
        H = np.concatenate([-d / np.where(r > 0, r, 1.0)[..., None], np.ones(r.shape + (1,))], axis=2)
        H = np.nan_to_num(H)
        e = rho - (r + x[:, 3:4])
        A = np.einsum("nki,nk,nkj->nij", H, w, H)
        b = np.einsum("nki,nk,nk->ni", H, w, e)
        ok = np.linalg.det(A) > 0
        A[~ok] = np.eye(4)
        step = np.linalg.solve(A, b[..., None])[..., 0]
        step[~ok] = 0.0
        x += step
        if np.all(np.linalg.norm(step, axis=1) < _GN_TOL):
            break
    return x, np.linalg.inv(A)


def earth_rotated_batch(sxyz, receiver):
    """``locmap.positioning.spp.earth_rotated`` for satellites ``(N, K, 3)`` and receivers ``(N, 3)``."""
    angle = OMEGA_E_GPS * np.linalg.norm(np.nan_to_num(sxyz - receiver[:, None, :]), axis=2) / C_LIGHT
    c, s = np.cos(angle), np.sin(angle)
    x, y = sxyz[..., 0], sxyz[..., 1]
    return np.stack([c * x + s * y, -s * x + c * y, sxyz[..., 2]], axis=-1)


def dense(offsets, *fields):
    """Ragged ``fields`` (each ``(total, ...)``, epoch i's rows ``offsets[i]:offsets[i + 1]``) as
    ``(N, K, ...)`` arrays padded with NaN, K the most rows of an epoch."""
    offsets = np.asarray(offsets)
    counts = np.diff(offsets)
    n, k = len(counts), int(counts.max(initial=0))
    epoch = np.repeat(np.arange(n), counts)
    slot = np.arange(offsets[-1] - offsets[0]) - np.repeat(offsets[:-1] - offsets[0], counts)
    out = []
    for f in fields:
        f = np.asarray(f, dtype=float)
        a = np.full((n, k) + f.shape[1:], np.nan)
        a[epoch, slot] = f[offsets[0] : offsets[-1]]
        out.append(a)
    return out
