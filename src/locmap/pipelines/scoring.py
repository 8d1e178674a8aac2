"""Score a pipeline Result against ground truth in the dataset's frame, without alignment."""

from __future__ import annotations

import numpy as np

from ..data.trajectory import Trajectory
from ..evaluation.consistency import fraction_within
from ..geometry.angles import wrap
from .base import Result


def truth_at(result: Result, truth: Trajectory) -> tuple[np.ndarray, np.ndarray]:
    """(mask of estimate epochs inside the truth's span, truth planar poses (K, 3) at those epochs)."""
    inside = (result.t >= truth.t[0]) & (result.t <= truth.t[-1])
    if not np.any(inside):
        return inside, np.empty((0, 3))
    return inside, truth.interpolate(result.t[inside]).planar


def score(result: Result, truth: Trajectory) -> tuple[dict, dict]:
    """Metrics (ate_rmse_m, ate_max_m, heading_rmse_rad, nees_mean, nees_within_95) and per-epoch series.

    NEES is over the pose (x, y, theta) when the result estimates a heading, else over (x, y), at the epochs
    whose covariance is positive definite (NaN elsewhere in the series).
    """
    inside, gt = truth_at(result, truth)
    if len(gt) == 0:
        return {}, {}
    est = result.mean[inside]
    err = np.zeros((len(gt), 3))
    err[:, :2] = est[:, :2] - gt[:, :2]
    dist = np.hypot(err[:, 0], err[:, 1])
    metrics = {"ate_rmse_m": float(np.sqrt(np.mean(dist**2))), "ate_max_m": float(np.max(dist))}
    dims = 3 if result.heading else 2
    if result.heading:
        err[:, 2] = wrap(est[:, 2] - gt[:, 2])
        metrics["heading_rmse_rad"] = float(np.sqrt(np.mean(err[:, 2] ** 2)))
    cov = result.cov[inside][:, :dims, :dims]
    e = err[:, :dims]
    nees = np.full(len(e), np.nan)
    definite = np.all(np.linalg.eigvalsh(cov) > 0.0, axis=1)  # e.g. a dead-reckoning start with P = 0
    if np.any(definite):
        ed = e[definite]
        nees[definite] = np.einsum("ni,ni->n", ed, np.linalg.solve(cov[definite], ed[..., None])[..., 0])
        metrics["nees_mean"] = float(np.mean(nees[definite]))
        metrics["nees_within_95"] = float(fraction_within(nees[definite], dims, 0.95))
    series = {
        "t": result.t[inside],
        "truth": gt,
        "error": e,
        "sigma": np.sqrt(np.einsum("nii->ni", cov)),
        "nees": nees,
    }
    return metrics, series
