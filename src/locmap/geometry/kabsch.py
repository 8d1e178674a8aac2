"""The closed-form rigid (or similarity) alignment of matched point sets: Kabsch / Umeyama by SVD.

Shared by beacon pose (landmarks seen in the body frame against the map) and ICP (each iteration's matched
scan points against the reference). 2-D or 3-D.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._checks import as_points, as_vector
from ..errors import GeometryError, InputError

__all__ = ["Alignment", "align_points"]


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
