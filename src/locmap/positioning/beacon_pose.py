"""Beacon-based pose: the pose from robot-relative observations of known landmarks (association known).

The lecture's model: p_l^n = p^n + C_b^n p_lr^b for each landmark l, with p_lr^b its position in the body
frame. ``align_points`` solves it in closed form (Kabsch / Umeyama by SVD, 2-D or 3-D, optionally with a
scale); ``beacon_pose`` solves the planar range-bearing form by Gauss-Newton from that closed form, with
covariance. Both need at least two distinct landmarks (three non-collinear in 3-D).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._checks import as_points, as_vector
from ..errors import GeometryError, InputError
from ..geometry.angles import wrap
from .fix import Fix, check_beacons, check_distinct, initial_guess, sigmas, weighted_fix

__all__ = ["Alignment", "align_points", "beacon_pose", "range_bearing", "range_bearing_jacobian"]


@dataclass(frozen=True)
class Alignment:
    """``target ~ scale * R @ source + t``: rotation ``R`` ``(d, d)``, translation ``t`` ``(d,)``, ``scale``,
    and the RMS of the remaining point residuals ``rms`` [m]."""

    R: np.ndarray
    t: np.ndarray
    scale: float
    rms: float


def align_points(source, target, weights=None, *, with_scale: bool = False) -> Alignment:
    """The rigid (or similarity) transform minimizing sum w_i |target_i - (s R source_i + t)|^2.

    ``source``, ``target`` ``(N, d)`` with d = 2 or 3, corresponding rows; Kabsch / Umeyama: R = U diag(1, ..,
    det(U V^T)) V^T from the SVD of the weighted cross-covariance, so R is a proper rotation. For a body-frame
    observation set (source) of map landmarks (target) it is the pose: R = C_b^n, t = p^n.
    GeometryError for fewer than 2 points (d = 2) or 3 (d = 3), or points too close to a line to fix R.
    """
    src = as_points(source, "source")
    dst = as_points(target, "target", src.shape[1])
    d = src.shape[1]
    if d not in (2, 3) or len(dst) != len(src):
        raise InputError(
            f"source and target must both have shape (N, 2) or (N, 3); got {src.shape}, {dst.shape}"
        )
    w = np.ones(len(src)) if weights is None else as_vector(weights, "weights", len(src))
    if np.any(w < 0.0) or not np.sum(w) > 0.0:
        raise InputError("weights must be non-negative and not all zero")
    need = 2 if d == 2 else 3
    if len(src) < need:
        raise GeometryError(f"a {d}-D alignment needs at least {need} points, got {len(src)}")
    w = w / np.sum(w)
    mu_s, mu_t = w @ src, w @ dst
    a, b = src - mu_s, dst - mu_t
    S = (b * w[:, None]).T @ a  # cross-covariance (target x source)
    U, sv, Vt = np.linalg.svd(S)
    spread = float(w @ np.sum(a * a, axis=1))
    if spread <= 0.0 or sv[need - 2] <= 1e-12 * max(sv[0], 1e-300):
        raise GeometryError("the points coincide or are collinear: the rotation is not determined")
    D = np.ones(d)
    D[-1] = np.sign(np.linalg.det(U @ Vt)) or 1.0
    R = (U * D) @ Vt
    scale = float(np.sum(sv * D) / spread) if with_scale else 1.0
    t = mu_t - scale * R @ mu_s
    resid = dst - (scale * src @ R.T + t)
    return Alignment(R, t, scale, float(np.sqrt(w @ np.sum(resid * resid, axis=1))))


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
