"""Self-calibration of a range model from many trilateration epochs (the chapter's calibration, 12.7).

Ranges that carry a systematic error follow r = s |p_k + R(h_k + phi) d_kj - b_kj| + o + noise: ``s`` and
``o`` the range scale and offset, ``phi`` a heading offset between the odometry frame and the beacons' frame
(zero and not estimated when every ``d_kj`` is zero), p_k the position at epoch k, h_k the odometry heading
there and d_kj the position where range j was taken, in the body frame at epoch k (``virtual``). One joint
Gauss-Newton over every epoch estimates the shared parameters and all positions, eliminating the positions
by the Schur complement so each iteration costs O(K); epochs are padded to a common size with zero weights.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import GeometryError, InputError

__all__ = ["PARAMETERS", "RangeCalibration", "calibrate_ranges"]

PARAMETERS = ("scale", "offset", "heading")
_HUBER = 1.345


@dataclass(frozen=True)
class RangeCalibration:
    """Estimated range ``scale``, ``offset`` [m] and ``heading`` offset [rad], their covariance ``cov``
    (over ``estimated``, the parameters solved for), the epoch ``positions`` (K, 2) [m], the range noise
    ``sigma`` [m] (the whitened residuals' RMS, corrected for the degrees of freedom, times the median of
    the given sigmas), ``iterations`` and whether it ``converged``."""

    scale: float
    offset: float
    heading: float
    estimated: tuple[str, ...]
    cov: np.ndarray
    positions: np.ndarray
    sigma: float
    iterations: int
    converged: bool


def calibrate_ranges(
    beacons,
    ranges,
    sigma,
    positions0,
    *,
    earlier=None,
    headings=None,
    estimate: tuple[str, ...] = ("scale", "offset"),
    heading0: float = 0.0,
    robust: bool = True,
    tol: float = 1e-8,
    position_tol: float = 1e-4,
    max_iter: int = 100,
) -> RangeCalibration:
    """Jointly estimate the range model and the K epoch positions from padded arrays.

    ``beacons`` (K, M, 2) [m], ``ranges`` (K, M) [m] and ``sigma`` (K, M) [m] per epoch, a NaN range marking
    padding; ``positions0`` (K, 2) the initial positions; ``earlier`` (K, M, 3) where each range was taken in
    the epoch's body frame and ``headings`` (K,) [rad] the odometry headings (both needed for "heading");
    ``estimate`` a subset of ("scale", "offset", "heading"); ``robust`` a Huber loss by IRLS. It stops when
    the parameters' step is below ``tol`` (relative) and every position's below ``position_tol`` [m].
    Epochs need at least three ranges; the parameters need redundancy (GeometryError when not determined).
    """
    b = np.asarray(beacons, dtype=float)
    z = np.asarray(ranges, dtype=float)
    s = np.asarray(sigma, dtype=float)
    p = np.array(positions0, dtype=float)
    if (
        b.ndim != 3
        or b.shape[2] != 2
        or z.shape != b.shape[:2]
        or s.shape != z.shape
        or p.shape != (len(b), 2)
    ):
        raise InputError(
            f"beacons (K, M, 2), ranges and sigma (K, M), positions0 (K, 2) expected; got {b.shape}, "
            f"{z.shape}, {s.shape}, {p.shape}"
        )
    unknown = [e for e in estimate if e not in PARAMETERS]
    if unknown:
        raise InputError(f"estimate must name parameters among {PARAMETERS}, got {unknown}")
    valid = np.isfinite(z)
    if np.any(valid.sum(axis=1) < 3):
        raise GeometryError("every epoch needs at least three ranges")
    d = np.zeros(b.shape[:2] + (3,)) if earlier is None else np.asarray(earlier, dtype=float)
    h = np.zeros(len(b)) if headings is None else np.asarray(headings, dtype=float)
    if "heading" in estimate and (earlier is None or headings is None):
        raise InputError("estimating the heading offset needs earlier and headings")
    if d.shape != b.shape[:2] + (3,) or h.shape != (len(b),):
        raise InputError(f"earlier must be (K, M, 3) and headings (K,); got {d.shape}, {h.shape}")
    z = np.where(valid, z, 0.0)
    w0 = np.where(valid, 1.0 / np.where(valid, s, 1.0) ** 2, 0.0)
    cols = [PARAMETERS.index(e) for e in estimate]
    c = np.array([1.0, 0.0, float(heading0)])
    converged, iterations = False, 0
    for iterations in range(1, max_iter + 1):  # noqa: B007 (reported after the loop)
        r, Jp, Jc = _linearize(b, z, d, h, p, c)
        Jc = Jc[..., cols]
        w = w0 * (_huber_weights(r * np.sqrt(w0)) if robust else 1.0)
        dp, dc, S = _schur_step(Jp, Jc, r, w)
        p = p + dp
        c[cols] = c[cols] + dc
        if np.max(np.abs(dp)) < tol * (1.0 + np.max(np.abs(p))) and np.all(
            np.abs(dc) < tol * (1.0 + np.abs(c[cols]))
        ):
            converged = True
            break
    r, Jp, Jc = _linearize(b, z, d, h, p, c)
    w = w0 * (_huber_weights(r * np.sqrt(w0)) if robust else 1.0)
    _, _, S = _schur_step(Jp, Jc[..., cols], r, w)
    cov = np.linalg.inv(S) if len(cols) else np.zeros((0, 0))
    e = (r * np.sqrt(w0))[valid]
    dof = max(int(valid.sum()) - 2 * len(b) - len(cols), 1)
    scale_noise = float(np.sqrt(np.sum(e**2) / dof))
    return RangeCalibration(
        float(c[0]),
        float(c[1]),
        float(c[2]),
        tuple(estimate),
        0.5 * (cov + cov.T),
        p,
        scale_noise * float(np.median(s[valid])),
        iterations,
        converged,
    )


def _linearize(b, z, d, h, p, c):
    """Residuals (K, M), their Jacobians' negatives: dh/dp (K, M, 2) and dh/d[s, o, phi] (K, M, 3)."""
    scale, offset, phi = c
    ang = h + phi
    cos, sin = np.cos(ang)[:, None], np.sin(ang)[:, None]
    shift = np.stack([cos * d[..., 0] - sin * d[..., 1], sin * d[..., 0] + cos * d[..., 1]], axis=-1)
    diff = p[:, None, :] + shift - b
    dist = np.linalg.norm(diff, axis=-1)
    dist = np.where(dist > 0.0, dist, 1e-12)
    u = diff / dist[..., None]
    r = z - (scale * dist + offset)
    Jp = scale * u
    dshift = np.stack([-sin * d[..., 0] - cos * d[..., 1], cos * d[..., 0] - sin * d[..., 1]], axis=-1)
    Jc = np.stack([dist, np.ones_like(dist), scale * np.sum(u * dshift, axis=-1)], axis=-1)
    return r, Jp, Jc


def _schur_step(Jp, Jc, r, w):
    """The Gauss-Newton step (dp (K, 2), dc (n,)) with the positions eliminated; the reduced matrix S."""
    A = np.einsum("kmi,km,kmj->kij", Jp, w, Jp)
    det = A[:, 0, 0] * A[:, 1, 1] - A[:, 0, 1] * A[:, 1, 0]
    if np.any(det <= 1e-12 * np.maximum(A[:, 0, 0] * A[:, 1, 1], 1e-300)):
        raise GeometryError("an epoch's beacons do not determine its position (collinear geometry)")
    Ainv = np.stack([np.stack([A[:, 1, 1], -A[:, 0, 1]], -1), np.stack([-A[:, 1, 0], A[:, 0, 0]], -1)], 1)
    Ainv = Ainv / det[:, None, None]
    gp = np.einsum("kmi,km,km->ki", Jp, w, r)
    n = Jc.shape[-1]
    if n == 0:
        return np.einsum("kij,kj->ki", Ainv, gp), np.zeros(0), np.zeros((0, 0))
    B = np.einsum("kmi,km,kmj->kij", Jp, w, Jc)
    C = np.einsum("kmi,km,kmj->ij", Jc, w, Jc)
    gc = np.einsum("kmi,km,km->i", Jc, w, r)
    AinvB = np.einsum("kij,kjl->kil", Ainv, B)
    S = C - np.einsum("kji,kjl->il", B, AinvB)
    rhs = gc - np.einsum("kji,kj->i", B, np.einsum("kij,kj->ki", Ainv, gp))
    sv = np.linalg.svd(S, compute_uv=False)
    if sv[-1] <= 1e-12 * sv[0]:
        raise GeometryError("the epochs do not determine the range model's parameters (no redundancy)")
    dc = np.linalg.solve(S, rhs)
    dp = np.einsum("kij,kj->ki", Ainv, gp - np.einsum("kij,j->ki", B, dc))
    return dp, dc, S


def _huber_weights(e):
    a = np.abs(e)
    return np.minimum(1.0, _HUBER / np.maximum(a, 1e-300))
