"""Beacon-based pose: the pose from robot-relative observations of known landmarks (association known).

The lecture's model: p_l^n = p^n + C_b^n p_lr^b for each landmark l, with p_lr^b its position in the body
frame. ``align_points`` solves it in closed form (Kabsch / Umeyama by SVD, 2-D or 3-D, optionally with a
scale); ``beacon_pose`` solves the planar range-bearing form by Gauss-Newton from that closed form, with
covariance. Both need at least two distinct landmarks (three non-collinear in 3-D).
"""

from __future__ import annotations

import numpy as np

from .._checks import as_vector
from ..errors import GeometryError
from ..geometry.angles import wrap
from ..geometry.kabsch import align_points
from .fix import Fix, check_beacons, check_distinct, initial_guess, sigmas, weighted_fix

__all__ = ["align_points", "beacon_pose", "range_bearing", "range_bearing_jacobian"]


def beacon_pose(
    landmarks,
    ranges,
    bearings,
    sigma_range=0.1,
    sigma_bearing=0.02,
    *,
    x0=None,
    loss: str | None = None,
    loss_scale: float | None = None,
    tol: float = 1e-12,
    max_iter: int = 50,
) -> Fix:
    """Pose ``[x, y, theta]`` [m, m, rad] by ranges [m], bearings [rad] ``(M,)`` to ``landmarks`` ``(M, 2)``.

    Bearings are against the robot's axis. Gauss-Newton on the stacked range and wrapped bearing residuals
    (noise ``sigma_range``, ``sigma_bearing``, scalars or ``(M,)``) from ``x0``, by default the closed form
    ``align_points`` of the robot-relative points (r cos phi, r sin phi). The covariance is (H^T R^-1 H)^-1;
    residuals are ordered [ranges, bearings]. Needs M >= 2 distinct landmarks.
    """
    lm, r = check_beacons(landmarks, ranges, "ranges", dims=(2,))
    phi = as_vector(bearings, "bearings", len(r))
    if len(lm) < 2:
        raise GeometryError(f"beacon pose needs at least 2 landmarks, got {len(lm)}")
    check_distinct(lm)
    sr, sb = sigmas(sigma_range, len(r), "sigma_range"), sigmas(sigma_bearing, len(r), "sigma_bearing")

    def closed_form():
        al = align_points(np.column_stack([r * np.cos(phi), r * np.sin(phi)]), lm)
        return np.array([al.t[0], al.t[1], np.arctan2(al.R[1, 0], al.R[0, 0])])

    z = np.concatenate([r, phi])
    m = len(r)

    def residual(x):
        e = z - range_bearing(x, lm)
        e[m:] = wrap(e[m:])
        return e

    return weighted_fix(
        residual,
        lambda x: range_bearing_jacobian(x, lm),
        initial_guess(x0, 3, closed_form),
        np.concatenate([sr, sb]),
        angle=2,
        loss=loss,
        loss_scale=loss_scale,
        tol=tol,
        max_iter=max_iter,
    )


def range_bearing(pose, landmarks) -> np.ndarray:
    """[ranges (M,), bearings (M,)] of ``landmarks`` ``(M, 2)`` from ``pose`` [x, y, theta] ``(2M,)``."""
    d = landmarks - pose[:2]
    return np.concatenate([np.hypot(d[:, 0], d[:, 1]), wrap(np.arctan2(d[:, 1], d[:, 0]) - pose[2])])


def range_bearing_jacobian(pose, landmarks) -> np.ndarray:
    """d[ranges, bearings] / d[x, y, theta] ``(2M, 3)``."""
    d = landmarks - pose[:2]
    q = np.sum(d * d, axis=1)
    if np.any(q == 0.0):
        raise GeometryError("the position coincides with a landmark")
    r = np.sqrt(q)
    Hr = np.column_stack([-d[:, 0] / r, -d[:, 1] / r, np.zeros(len(r))])
    Hb = np.column_stack([d[:, 1] / q, -d[:, 0] / q, -np.ones(len(r))])
    return np.vstack([Hr, Hb])
