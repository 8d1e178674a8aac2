"""Trilateration: a 2-D or 3-D position from ranges to known beacons.

Three methods, as the chapter gives them: the linear least-squares solution by pairwise subtraction of the
circle equations (12.27-12.30), iterative Gauss-Newton least squares on r_i = |p - b_i| (12.31-12.34), and the
circle-intersection clustering procedure (Section 12.4.1). Ranges may follow a calibrated range model
``r_measured = scale * |p - b| + offset``; the methods undo it before solving.
"""

from __future__ import annotations

import numpy as np

from ..errors import GeometryError, InputError
from .fix import (
    Fix,
    check_beacons,
    check_distinct,
    check_spread,
    condition_number,
    initial_guess,
    sigmas,
    weighted_fix,
)

__all__ = [
    "circle_intersection",
    "range_jacobian",
    "trilaterate",
    "trilaterate_circles",
    "trilaterate_linear",
]


def trilaterate(
    beacons,
    ranges,
    sigma=1.0,
    *,
    x0=None,
    scale: float = 1.0,
    offset: float = 0.0,
    loss: str | None = None,
    loss_scale: float | None = None,
    tol: float = 1e-12,
    max_iter: int = 50,
) -> Fix:
    """Position ``(d,)`` [m] from ``ranges`` ``(M,)`` [m] to ``beacons`` ``(M, d)`` (d = 2, 3), Gauss-Newton.

    ``sigma`` (scalar or ``(M,)``) is the range noise [m]; ``x0`` the initial guess (default: the linear
    solution, or the beacons' centroid where that is singular); ``loss`` "huber" or "cauchy" for robustness.
    The covariance is (H^T R^-1 H)^-1 at the solution (12.34). Needs M >= d + 1 non-coplanar beacons
    (GeometryError otherwise): with exactly d the two mirror solutions cannot be told apart.
    """
    b, r = _prepare(beacons, ranges, scale, offset)
    s = sigmas(sigma, len(r)) / abs(scale)
    return weighted_fix(
        lambda p: r - np.linalg.norm(p - b, axis=1),
        lambda p: _range_jacobian(p, b),
        initial_guess(x0, b.shape[1], lambda: _linear(b, r, s)[0]),
        s,
        loss=loss,
        loss_scale=loss_scale,
        tol=tol,
        max_iter=max_iter,
    )


def trilaterate_linear(beacons, ranges, sigma=1.0, *, scale: float = 1.0, offset: float = 0.0) -> Fix:
    """Position ``(d,)`` [m] by linear least squares on the circle equations less the last one (12.27-12.30).

    Subtracting |p - b_M|^2 = r_M^2 from |p - b_i|^2 = r_i^2 leaves 2 (b_M - b_i)^T p = r_i^2 - r_M^2 -
    |b_i|^2 + |b_M|^2, linear in p. It is solved weighted by the inverse covariance of the right side
    (2 r_i sigma_i and 2 r_M sigma_M, correlated through r_M), which is also the fix's covariance to first
    order.
    """
    b, r = _prepare(beacons, ranges, scale, offset)
    s = sigmas(sigma, len(r)) / abs(scale)
    x, cov, A = _linear(b, r, s)
    return Fix(
        x,
        cov,
        r - np.linalg.norm(x - b, axis=1),
        1,
        True,
        condition_number(A, np.ones(len(A))),
        np.ones(len(r), dtype=bool),
    )


def trilaterate_circles(beacons, ranges, sigma=1.0, *, scale: float = 1.0, offset: float = 0.0) -> Fix:
    """2-D position [m] by the chapter's circle-intersection clustering (Section 12.4.1), M >= 3 beacons.

    Every pair of circles gives its intersection points (``circle_intersection`` with ``nearest=True``, so
    noisy circles that just miss give their closest point); the cluster starts with the two closest points
    from different pairs and grows by the point nearest its centroid until it holds M points; the fix is the
    final centroid. The covariance is the first-order (H^T R^-1 H)^-1 at the fix.
    """
    b, r = _prepare(beacons, ranges, scale, offset, dims=(2,))
    s = sigmas(sigma, len(r)) / abs(scale)
    points, pair = [], []
    for i in range(len(b)):
        for j in range(i + 1, len(b)):
            found = circle_intersection(b[i], r[i], b[j], r[j], nearest=True)
            points.extend(found)
            pair.extend([i * len(b) + j] * len(found))
    pts, pair = np.asarray(points), np.asarray(pair)
    d = np.linalg.norm(pts[:, None] - pts[None], axis=-1)
    d[pair[:, None] == pair[None, :]] = np.inf  # the first two come from different pairs of circles
    first = np.unravel_index(np.argmin(d), d.shape)
    cluster = [int(first[0]), int(first[1])]
    while len(cluster) < len(b):
        centroid = pts[cluster].mean(axis=0)
        dist = np.linalg.norm(pts - centroid, axis=1)
        dist[cluster] = np.inf
        cluster.append(int(np.argmin(dist)))
    x = pts[cluster].mean(axis=0)
    H = _range_jacobian(x, b)
    A = H / s[:, None]
    return Fix(
        x,
        np.linalg.inv(A.T @ A),
        r - np.linalg.norm(x - b, axis=1),
        0,
        True,
        condition_number(H, s),
        np.ones(len(r), dtype=bool),
    )


def circle_intersection(
    c1, r1: float, c2, r2: float, *, nearest: bool = False, tol: float = 1e-9
) -> np.ndarray:
    """Intersection points ``(K, 2)`` of the circles (c1, r1) and (c2, r2) in the plane.

    K = 2 where they cross, K = 1 where they touch (|d - (r1 + r2)| or |d - |r1 - r2|| within ``tol`` times
    the scale). Where they miss (apart or one inside the other) GeometryError is raised, unless ``nearest``:
    then the one point on the line of centres midway between the two circles is returned. Concentric circles
    (d within ``tol``) always raise GeometryError: every or no point of the circle would do.
    """
    c1, c2 = np.asarray(c1, dtype=float), np.asarray(c2, dtype=float)
    if c1.shape != (2,) or c2.shape != (2,):
        raise InputError(f"circle centres must have shape (2,), got {c1.shape} and {c2.shape}")
    if not (r1 >= 0.0 and r2 >= 0.0):
        raise InputError(f"circle radii must be non-negative, got {r1} and {r2}")
    delta = c2 - c1
    d = float(np.hypot(*delta))
    eps = tol * max(d, r1, r2, 1.0)
    if d <= eps:
        raise GeometryError("the circles are concentric: their intersection is not a point")
    u = delta / d
    a = (d * d + r1 * r1 - r2 * r2) / (2.0 * d)  # along the centre line, from c1
    h2 = r1 * r1 - a * a
    touching = abs(d - (r1 + r2)) <= eps or abs(d - abs(r1 - r2)) <= eps
    if touching:
        return (c1 + a * u)[None]
    if h2 < 0.0:
        if not nearest:
            kind = "apart" if d > r1 + r2 else "one inside the other"
            raise GeometryError(f"the circles do not intersect ({kind})")
        # the point of each circle on the centre line nearest the other circle
        if d > r1 + r2:
            p1, p2 = c1 + r1 * u, c2 - r2 * u
        elif r1 > r2:
            p1, p2 = c1 + r1 * u, c2 + r2 * u
        else:
            p1, p2 = c1 - r1 * u, c2 - r2 * u
        return (0.5 * (p1 + p2))[None]
    h = np.sqrt(h2)
    foot = c1 + a * u
    perp = np.array([-u[1], u[0]])
    return np.stack([foot + h * perp, foot - h * perp])


def range_jacobian(p, beacons) -> np.ndarray:
    """d|p - b_i|/dp ``(M, d)``: the unit vectors from each beacon to ``p``."""
    return _range_jacobian(np.asarray(p, dtype=float), np.asarray(beacons, dtype=float))


def _range_jacobian(p, b):
    diff = p - b
    dist = np.linalg.norm(diff, axis=1)
    if np.any(dist == 0.0):
        raise GeometryError("the position coincides with a beacon: the range Jacobian is undefined there")
    return diff / dist[:, None]


def _prepare(beacons, ranges, scale, offset, dims=(2, 3)):
    b, r = check_beacons(beacons, ranges, "ranges", dims)
    if not (np.isfinite(scale) and scale > 0.0 and np.isfinite(offset)):
        raise InputError(f"scale must be positive and offset finite, got {scale} and {offset}")
    dim = b.shape[1]
    if len(b) < dim + 1:
        raise GeometryError(f"{dim}-D trilateration needs at least {dim + 1} beacons, got {len(b)}")
    check_distinct(b)
    check_spread(b, dim)
    r = (r - offset) / scale
    if np.any(r < 0.0):
        raise InputError("ranges (after the range model's offset) must be non-negative")
    return b, r


def _linear(b, r, s):
    """(x, cov, whitened A) of the linear pairwise-subtraction solution, weighted by its own noise."""
    A = 2.0 * (b[-1] - b[:-1])
    y = r[:-1] ** 2 - r[-1] ** 2 - np.sum(b[:-1] ** 2, axis=1) + np.sum(b[-1] ** 2)
    # y_i depends on r_i and on the shared r_M: C = D_i + 4 r_M^2 s_M^2 (all ones)
    C = np.diag((2.0 * r[:-1] * s[:-1]) ** 2) + (2.0 * r[-1] * s[-1]) ** 2
    if not np.all(np.diag(C) > 0.0):
        C = C + np.eye(len(C)) * 1e-12 * max(float(np.max(np.abs(b))), 1.0) ** 2
    L = np.linalg.cholesky(C)
    Aw = np.linalg.solve(L, A)
    yw = np.linalg.solve(L, y)
    U, sv, Vt = np.linalg.svd(Aw, full_matrices=False)
    if sv[-1] <= 1e-12 * sv[0]:
        raise GeometryError("the beacons do not determine the linear trilateration (collinear or coplanar)")
    x = Vt.T @ ((U.T @ yw) / sv)
    cov = (Vt.T / sv**2) @ Vt
    return x, 0.5 * (cov + cov.T), Aw
