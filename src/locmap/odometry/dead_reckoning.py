"""Dead reckoning: integrate a drive's inputs from an initial pose, propagating the covariance.

The mean follows x_{k+1} = f(x_k, u_k); the covariance P_{k+1} = F P_k F^T + G U_k G^T with
(F, G) = model.jacobians(x_k, u_k) and U_k the input covariance: the EKF's prediction without updates.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._checks import as_matrix
from ..errors import InputError

__all__ = ["DeadReckoning", "dead_reckon"]


@dataclass(frozen=True)
class DeadReckoning:
    """Poses ``(N + 1, 3)`` [m, m, rad] and covariances ``(N + 1, 3, 3)``: the start, then each input's."""

    poses: np.ndarray
    covs: np.ndarray

    @property
    def position_sigma(self) -> np.ndarray:
        """sqrt of the largest eigenvalue of each position covariance ``(N + 1,)`` [m]."""
        return np.sqrt(np.linalg.eigvalsh(self.covs[:, :2, :2])[:, -1])


def dead_reckon(model, x0, P0, inputs, input_covs=None) -> DeadReckoning:
    """Integrate ``inputs`` (N, m) through ``model`` from ``x0`` (3,) with covariance ``P0`` (3, 3).

    ``input_covs`` (N, m, m) is each input's covariance U_k (None: no input noise, P only rotates). The
    model needs ``f(x, u)`` and ``jacobians(x, u)`` vectorized over a batch (every drive of
    ``locmap.models.drives`` and the Unicycle). The world frame is the frame of ``x0``.
    """
    x0 = np.asarray(x0, dtype=float)
    P0 = np.asarray(P0, dtype=float)
    if x0.shape != (3,) or not np.all(np.isfinite(x0)):
        raise InputError(f"x0 must be a finite pose [x, y, theta], got {x0!r}")
    if P0.shape != (3, 3) or not np.all(np.isfinite(P0)):
        raise InputError(f"P0 must be a finite (3, 3) covariance, got shape {P0.shape}")
    u = as_matrix(inputs, "inputs", (None, None))
    n, m = u.shape
    if input_covs is not None:
        U = np.asarray(input_covs, dtype=float)
        if U.shape != (n, m, m):
            raise InputError(f"input_covs must have shape ({n}, {m}, {m}), got {U.shape}")
    poses = np.empty((n + 1, 3))
    poses[0] = x0
    x = x0
    for k in range(n):
        x = model.f(x, u[k])
        poses[k + 1] = x
    covs = np.empty((n + 1, 3, 3))
    covs[0] = P0
    if n == 0:
        return DeadReckoning(poses, covs)
    F, G = model.jacobians(poses[:-1], u)
    noise = np.zeros((n, 3, 3)) if input_covs is None else G @ U @ np.swapaxes(G, -1, -2)
    P = P0
    for k in range(n):
        P = F[k].dot(P).dot(F[k].T) + noise[k]
        covs[k + 1] = P
    return DeadReckoning(poses, 0.5 * (covs + np.swapaxes(covs, -1, -2)))
