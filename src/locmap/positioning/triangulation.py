"""Triangulation: a planar pose [x, y, theta] from bearings to known beacons, against the robot's axis.

The bearing equation (12.35) is phi_i = atan2(y_i - y, x_i - x) - theta. Three beacons determine the pose
(the closed form ``triangulate_three``); more are combined by Gauss-Newton (``triangulate``). Where the robot
and the beacons lie near one circle the pose is poorly determined (the chapter's warning): the fix carries the
condition number of the whitened Jacobian, and a fix beyond ``max_condition`` is refused with a GeometryError.
"""

from __future__ import annotations

import numpy as np

from ..errors import GeometryError, InputError
from ..geometry.angles import circular_mean, wrap
from .fix import Fix, check_beacons, check_distinct, initial_guess, sigmas, weighted_fix

__all__ = ["MAX_CONDITION", "bearing_jacobian", "bearings_from", "triangulate", "triangulate_three"]

MAX_CONDITION = 1e6


def triangulate(
    beacons,
    bearings,
    sigma=0.01,
    *,
    x0=None,
    loss: str | None = None,
    loss_scale: float | None = None,
    max_condition: float = MAX_CONDITION,
    tol: float = 1e-12,
    max_iter: int = 50,
) -> Fix:
    """Pose ``[x, y, theta]`` [m, m, rad] from ``bearings`` ``(M,)`` [rad] to ``beacons`` ``(M, 2)``, M >= 3.

    Gauss-Newton on the wrapped bearing residuals (12.35) from ``x0`` (default: ``triangulate_three`` on the
    best-conditioned triple); ``sigma`` the bearing noise [rad]; the covariance is (H^T R^-1 H)^-1.
    """
    b, phi = _prepare(beacons, bearings)
    s = sigmas(sigma, len(phi))
    fix = weighted_fix(
        lambda x: wrap(phi - bearings_from(x, b)),
        lambda x: bearing_jacobian(x, b),
        initial_guess(x0, 3, lambda: _best_triple_start(b, phi)),
        s,
        angle=2,
        loss=loss,
        loss_scale=loss_scale,
        tol=tol,
        max_iter=max_iter,
    )
    cond = fix.condition
    if not cond <= max_condition:
        raise GeometryError(
            f"the bearing geometry cannot support a fix: condition number {cond:.3g} > {max_condition:.3g} "
            "(robot and beacons near one circle, or bearings nearly equal)"
        )
    return fix


def triangulate_three(beacons, bearings, *, tol: float = 1e-9) -> np.ndarray:
    """Pose ``[x, y, theta]`` in closed form from the bearings ``(3,)`` [rad] to three beacons ``(3, 2)``.

    The robot sees each pair of beacons (i, k) under the angle a = phi_k - phi_i, so it lies on the circle
    through both whose centre is their midpoint plus cot(a) / 2 times their difference turned by +90 degrees
    (inscribed angle theorem). The circles of the pairs (i, k) and (k, j) meet at beacon k and at the robot,
    the mirror image of beacon k in the line of the two centres; theta is then the circular mean of
    atan2(b_i - p) - phi_i. The middle beacon k is chosen to keep both angles away from 0 and pi.
    GeometryError when the three beacons and the robot lie on one circle (the centres coincide) or the
    robot is collinear with every pair.
    """
    b, phi = _prepare(beacons, bearings)
    if len(b) != 3:
        raise InputError(f"triangulate_three takes exactly 3 beacons, got {len(b)}")
    return _three(b, phi, tol)


def bearings_from(pose, beacons) -> np.ndarray:
    """Bearings ``(M,)`` [rad] of ``beacons`` ``(M, 2)`` against the axis of ``pose`` [x, y, theta]."""
    d = beacons - pose[:2]
    return wrap(np.arctan2(d[:, 1], d[:, 0]) - pose[2])


def bearing_jacobian(pose, beacons) -> np.ndarray:
    """d phi_i / d[x, y, theta] ``(M, 3)``: [dy / q, -dx / q, -1] with (dx, dy) = b_i - p, q = dx^2 + dy^2."""
    d = beacons - pose[:2]
    q = np.sum(d * d, axis=1)
    if np.any(q == 0.0):
        raise GeometryError("the position coincides with a beacon: its bearing is undefined")
    return np.column_stack([d[:, 1] / q, -d[:, 0] / q, -np.ones(len(q))])


def _three(b, phi, tol):
    scale = max(float(np.max(np.abs(b - b.mean(axis=0)))), 1e-300)
    best, best_score = None, -1.0
    for k in range(3):
        i, j = [m for m in range(3) if m != k]
        a_ik, a_kj = wrap(phi[k] - phi[i]), wrap(phi[j] - phi[k])
        score = min(abs(np.sin(a_ik)), abs(np.sin(a_kj)))
        if score > best_score:
            best, best_score = (i, k, j, a_ik, a_kj), score
    i, k, j, a_ik, a_kj = best
    if best_score <= tol:
        raise GeometryError("the robot is collinear with the beacons: the bearings cannot fix its position")
    c1 = _circle_centre(b[i], b[k], a_ik)
    c2 = _circle_centre(b[k], b[j], a_kj)
    axis = c2 - c1
    n = float(np.hypot(*axis))
    if n <= tol * scale:
        raise GeometryError("the robot and the three beacons lie on one circle: the position is undetermined")
    u = axis / n
    foot = c1 + np.dot(b[k] - c1, u) * u
    p = 2.0 * foot - b[k]
    d = b - p
    if np.min(np.hypot(d[:, 0], d[:, 1])) <= tol * scale:
        raise GeometryError("the bearings put the robot on a beacon: the geometry cannot support a fix")
    theta = circular_mean(np.arctan2(d[:, 1], d[:, 0]) - phi)
    return np.array([p[0], p[1], float(wrap(theta))])


def _circle_centre(bi, bk, a):
    """Centre of the circle of points that see bk at angle a counter-clockwise from bi."""
    diff = bk - bi
    return 0.5 * (bi + bk) + 0.5 / np.tan(a) * np.array([-diff[1], diff[0]])


def _best_triple_start(b, phi):
    """``_three`` on the triple of beacons whose bearing differences are farthest from 0 and pi."""
    m = len(b)
    if m == 3:
        return _three(b, phi, 1e-9)
    best, best_score = None, -1.0
    for i in range(m):
        for j in range(i + 1, m):
            for k in range(j + 1, m):
                idx = [i, j, k]
                a = wrap(phi[idx] - np.roll(phi[idx], 1))
                score = float(np.min(np.abs(np.sin(a))))
                if score > best_score:
                    best, best_score = idx, score
    return _three(b[best], phi[best], 1e-9)


def _prepare(beacons, bearings):
    b, phi = check_beacons(beacons, bearings, "bearings", dims=(2,))
    if len(b) < 3:
        raise GeometryError(f"triangulation needs at least 3 beacons, got {len(b)}")
    check_distinct(b)
    return b, wrap(phi)
