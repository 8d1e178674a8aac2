"""Robust trilateration by RANSAC: real ranges carry outliers (multipath, wrong beacon ids).

For a Huber or Cauchy loss instead, pass ``loss=`` to ``trilaterate``, ``triangulate``, ``multilaterate`` or
``beacon_pose`` (iteratively reweighted least squares in ``locmap.estimation.least_squares``).
"""

from __future__ import annotations

import numpy as np

from ..errors import GeometryError, InputError
from .fix import Fix, check_beacons, sigmas
from .trilateration import trilaterate, trilaterate_linear

__all__ = ["ransac_trilaterate"]


def ransac_trilaterate(
    beacons,
    ranges,
    sigma=1.0,
    rng: np.random.Generator | None = None,
    *,
    threshold: float = 3.0,
    iterations: int = 50,
    scale: float = 1.0,
    offset: float = 0.0,
) -> Fix:
    """Trilateration that ignores outlying ranges: ``Fix.inliers`` marks the ranges kept.

    Each of ``iterations`` hypotheses is the linear fix of d + 1 beacons drawn with ``rng``; ranges within
    ``threshold`` sigmas of it are its inliers. The largest inlier set (ties: smallest squared error) is
    refined by Gauss-Newton (``trilaterate``), and its inliers recomputed once at the refined fix. With only
    d + 1 beacons nothing can be rejected and this is ``trilaterate``. GeometryError when no hypothesis has
    d + 2 inliers and more beacons exist: the outliers cannot be told apart.
    """
    b, r = check_beacons(beacons, ranges, "ranges")
    if not isinstance(rng, np.random.Generator):
        raise InputError("rng must be a numpy.random.Generator")
    s = sigmas(sigma, len(r))
    dim = b.shape[1]
    minimal = dim + 1
    if len(b) <= minimal:
        return trilaterate(b, r, s, scale=scale, offset=offset)
    best, best_key = None, (0, -np.inf)
    for _ in range(int(iterations)):
        idx = rng.choice(len(b), size=minimal, replace=False)
        try:
            x = trilaterate_linear(b[idx], r[idx], s[idx], scale=scale, offset=offset).x
        except GeometryError:
            continue
        e = ((r - offset) / scale - np.linalg.norm(x - b, axis=1)) / (s / scale)
        inl = np.abs(e) <= threshold
        key = (int(inl.sum()), -float(np.sum(e[inl] ** 2)))
        if key > best_key:
            best, best_key = inl, key
    if best is None or best_key[0] < minimal + 1:
        raise GeometryError("RANSAC found no consistent subset of ranges: the outliers cannot be told apart")
    fix = trilaterate(b[best], r[best], s[best], scale=scale, offset=offset)
    e = ((r - offset) / scale - np.linalg.norm(fix.x - b, axis=1)) / (s / scale)
    inl = np.abs(e) <= threshold
    if inl.sum() >= minimal and not np.array_equal(inl, best):
        fix = trilaterate(b[inl], r[inl], s[inl], scale=scale, offset=offset, x0=fix.x)
    else:
        inl = best
    resid = (r - offset) / scale - np.linalg.norm(fix.x - b, axis=1)
    return Fix(fix.x, fix.cov, resid, fix.iterations, fix.converged, fix.condition, inl)
