"""Iterative closest point in 2-D and 3-D: point-to-point, point-to-plane and generalized ICP with covariance.

The lecture's three steps, repeated: (1) match each source point, moved by the current transform, to its
closest target point (a k-d tree; pairs farther than ``max_distance`` are dropped); (2) solve the transform
that best aligns the matched pairs in least squares; (3) apply it and repeat until the step is below both
tolerances, or undoes the previous step to within them (the matches alternate between two sets, a 2-cycle
that point-to-plane and GICP can fall into), which is reported as converged; or until ``max_iter`` steps.

Step (2) by method, for a source point p moved to p' = T p, matched to target q:

- ``p2p``: min sum w |p' - q|^2, closed form (Kabsch by SVD, ``geometry.kabsch.align_points``);
- ``p2plane``: min sum w (n . (p' - q))^2 with n the target normal at q (``estimate_normals``), one
  Gauss-Newton step on the linearized transform (Chen and Medioni 1992; Low 2004);
- ``gicp``: min sum w d^T (C_q + R C_p R^T)^-1 d, d = p' - q, with plane-like covariances of both clouds
  (``plane_covariances``; Segal, Haehnel and Thrun 2009), one Gauss-Newton step.

The weights w come from trimming or a robust loss (``robust.pair_weights``).

**Perturbation and covariance.** The transform is updated on the left, T <- Exp(delta) T, in the target
frame, with delta = [x, y, z, rx, ry, rz] (``geometry.se3.exp``, translation first) or [x, y, theta] in 2-D
(``geometry.se2.exp``). The result's covariance is that of delta: T_true = Exp(delta) T_hat with
delta ~ N(0, cov).
It is sigma^2 H^-1 with H = sum w J^T A J the Gauss-Newton Hessian at the solution (J = d p' / d delta =
[I, -[p']x] in 3-D, [I, perp(p')] in 2-D; A = I, n n^T or the GICP information) and sigma^2 = sum w r^T A r /
(m - dof) the residual variance per scalar residual (m of them: d per pair for p2p, one for p2plane and
for GICP, whose plane-like covariances make A nearly n n^T / (2 epsilon), point-to-plane with weight
1 / (2 epsilon); counting d per GICP pair would divide the normal residual's variance by d, a Monte Carlo
NEES of 3.3 times its dof). For weights 0 or 1 (gating, trimming) and residual noise of equal variance
this is Censi's (ICRA 2007)
(d2J/dx2)^-1 (d2J/dz dx) Sigma_z (d2J/dz dx)^T (d2J/dx2)^-1 with fixed correspondences; for robust weights
it is the usual IRLS approximation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from .._checks import as_matrix, as_points
from ..errors import GeometryError, InputError
from ..geometry import se2, se3
from ..geometry.kabsch import align_points
from .preprocess import estimate_normals, plane_covariances
from .robust import check_robust, pair_weights

__all__ = ["BACKENDS", "METHODS", "Registration", "exp_left", "icp", "log_left", "point_jacobians",
           "small_inverse"]  # fmt: skip

METHODS = ("p2p", "p2plane", "gicp")
BACKENDS = ("numpy", "small_gicp")


@dataclass(frozen=True)
class Registration:
    """An ICP result.

    ``T`` ``(d + 1, d + 1)`` is T_target_source (maps source points into the target frame); ``cov`` ``(3, 3)``
    over [x, y, theta] or ``(6, 6)`` over [x, y, z, rx, ry, rz], the left perturbation in the target frame
    (see the module docstring); ``iterations`` the steps taken; ``converged`` whether the last step was
    below both tolerances; ``fitness`` the fraction of source points matched within ``max_distance`` at ``T``
    and ``inlier_rmse`` [m] the RMS distance of those pairs; ``inliers`` their number.
    """

    T: np.ndarray
    cov: np.ndarray
    iterations: int
    converged: bool
    fitness: float
    inlier_rmse: float
    inliers: int
    method: str
    backend: str


def icp(
    source,
    target,
    init=None,
    *,
    method: str = "p2p",
    max_distance: float = 1.0,
    max_iter: int = 50,
    tol_translation: float = 1e-6,
    tol_rotation: float = 1e-6,
    loss: str | None = None,
    loss_scale: float | None = None,
    trim: float = 1.0,
    k: int = 10,
    backend: str = "numpy",
) -> Registration:
    """Register ``source`` ``(N, d)`` onto ``target`` ``(M, d)`` (d = 2 or 3) from ``init`` (T_target_source
    ``(d + 1, d + 1)``, default identity); see the module docstring.

    ``max_distance`` [m] gates the pairs; convergence when the step's translation is below ``tol_translation``
    [m] and its rotation angle below ``tol_rotation`` [rad] (or the step undoes the previous one as closely);
    ``loss`` (None, "huber", "cauchy", "geman_mcclure") with ``loss_scale`` (default from the residuals) or
    ``trim`` weight the pairs; ``k`` neighbours give normals and covariances. ``backend="small_gicp"`` (3-D,
    no loss or trimming; ``pip install locmap[small_gicp]``) solves with that library, which also gives the
    covariance and fit (``small_gicp_backend``). GeometryError when fewer pairs than the transform needs lie
    within ``max_distance``.
    """
    src = as_points(source, "source")
    tgt = as_points(target, "target", src.shape[1])
    d = src.shape[1]
    if d not in (2, 3):
        raise InputError(
            f"source and target must be (N, 2) or (N, 3) points, got {src.shape} and {tgt.shape}"
        )
    T0 = np.eye(d + 1) if init is None else as_matrix(init, "init", (d + 1, d + 1))
    if method not in METHODS:
        raise InputError(f"method must be one of {METHODS}, got {method!r}")
    if backend not in BACKENDS:
        raise InputError(f"backend must be one of {BACKENDS}, got {backend!r}")
    check_robust(loss, loss_scale, trim)
    if not float(max_distance) > 0.0 or int(max_iter) < 1:
        raise InputError(f"max_distance must be positive and max_iter >= 1, got {max_distance}, {max_iter}")
    if backend == "small_gicp" and (d != 3 or loss is not None or trim < 1.0):
        raise InputError("backend 'small_gicp' registers 3-D points without loss or trim")
    if backend == "small_gicp":
        from .small_gicp_backend import align_small_gicp

        solved = align_small_gicp(
            src, tgt, T0, method, float(max_distance), int(max_iter), tol_translation, tol_rotation, int(k)
        )
        return Registration(*solved, method, backend)
    problem = _Problem(src, tgt, method, float(max_distance), int(k))
    T, iterations, converged, previous = T0, 0, False, None
    while iterations < int(max_iter):
        pairs = problem.match(T)  # (1) closest points
        w = pair_weights(pairs.r, loss, loss_scale, trim)
        step = problem.step(pairs, w)  # (2) least-squares transform
        T = step @ T  # (3) apply, repeat
        iterations += 1
        if _small(step, tol_translation, tol_rotation) or (
            previous is not None and _small(step @ previous, tol_translation, tol_rotation)
        ):
            converged = True
            break
        previous = step
    pairs = problem.match(T)
    w = pair_weights(pairs.r, loss, loss_scale, trim)
    dist = np.linalg.norm(pairs.e, axis=1)
    return Registration(
        T,
        problem.covariance(pairs, w),
        iterations,
        converged,
        len(dist) / len(src),
        float(np.sqrt(np.mean(dist**2))),
        len(dist),
        method,
        backend,
    )


@dataclass(frozen=True)
class _Pairs:
    """Matched pairs at one transform: source indices ``i``, target indices ``j``, moved source points ``p``,
    residual vectors ``e = p - q``, the scalar residuals ``r`` the weights act on and, for GICP, each pair's
    information ``A`` ``(m, d, d)``."""

    i: np.ndarray
    j: np.ndarray
    p: np.ndarray
    e: np.ndarray
    r: np.ndarray
    A: np.ndarray | None = None


class _Problem:
    """The clouds, the target's k-d tree and what the method needs of each cloud (normals, covariances)."""

    def __init__(self, src, tgt, method, max_distance, k):
        self.src, self.tgt, self.method, self.max_distance = src, tgt, method, max_distance
        self.d = src.shape[1]
        self.dof = 3 if self.d == 2 else 6
        self.tree = cKDTree(tgt)
        if method == "p2plane":
            self.normals = estimate_normals(tgt, k, self.tree)
        if method == "gicp":
            self.cov_t = plane_covariances(tgt, k, tree=self.tree)
            self.cov_s = plane_covariances(src, k)
        self.need = 2 if self.d == 2 else 3

    def match(self, T) -> _Pairs:
        moved = self.src @ T[: self.d, : self.d].T + T[: self.d, self.d]
        dist, j = self.tree.query(moved, distance_upper_bound=self.max_distance)
        i = np.flatnonzero(np.isfinite(dist))
        if len(i) < max(self.need, self.dof if self.method == "p2plane" else 0):
            raise GeometryError(
                f"only {len(i)} source points lie within max_distance {self.max_distance} m of the target"
            )
        j, p = j[i], moved[i]
        e = p - self.tgt[j]
        if self.method == "p2p":
            return _Pairs(i, j, p, e, dist[i])
        if self.method == "p2plane":
            return _Pairs(i, j, p, e, np.einsum("ni,ni->n", self.normals[j], e))
        R = T[: self.d, : self.d]
        A = small_inverse(self.cov_t[j] + R @ self.cov_s[i] @ R.T)
        return _Pairs(i, j, p, e, np.sqrt(np.einsum("ni,ni->n", e, (A @ e[:, :, None])[:, :, 0])), A)

    def step(self, pairs: _Pairs, w) -> np.ndarray:
        """The transform (d + 1, d + 1) of one least-squares step, applied on the left."""
        if self.method == "p2p":
            al = align_points(pairs.p, pairs.p - pairs.e, w)
            step = np.eye(self.d + 1)
            step[: self.d, : self.d], step[: self.d, self.d] = al.R, al.t
            return step
        H, g = self._normal_equations(pairs, w)
        try:
            delta = -np.linalg.solve(H, g)
        except np.linalg.LinAlgError:
            raise GeometryError("the matched points do not constrain every degree of freedom") from None
        return exp_left(delta)

    def covariance(self, pairs: _Pairs, w) -> np.ndarray:
        """sigma^2 H^-1 at the pairs' transform (module docstring)."""
        H, _ = self._normal_equations(pairs, w)
        if self.method == "p2p":
            chi2, m = float(w @ np.sum(pairs.e**2, axis=1)), self.d * float(np.sum(w > 0))
        else:  # a GICP pair carries one residual, along its normal (module docstring)
            chi2, m = float(w @ pairs.r**2), float(np.sum(w > 0))
        if m <= self.dof:
            raise GeometryError(f"{m:.0f} residuals cannot give the covariance of {self.dof} parameters")
        try:
            cov = chi2 / (m - self.dof) * np.linalg.inv(H)
        except np.linalg.LinAlgError:
            raise GeometryError("the matched points do not constrain every degree of freedom") from None
        return 0.5 * (cov + cov.T)

    def _normal_equations(self, pairs: _Pairs, w):
        """H = sum w J^T A J and g = sum w J^T A e over the pairs."""
        J = point_jacobians(pairs.p)
        if self.method == "p2plane":
            J = (self.normals[pairs.j][:, None, :] @ J)[:, 0, :]
            e = pairs.r[:, None]
        else:
            e = pairs.e
        AJ = J if pairs.A is None else pairs.A @ J
        wAJ = (AJ * w[:, None, None]) if J.ndim == 3 else AJ * w[:, None]
        flat = J.reshape(-1, self.dof), wAJ.reshape(-1, self.dof)
        return flat[1].T @ flat[0], flat[1].T @ e.reshape(-1)


def small_inverse(S) -> np.ndarray:
    """Inverses ``(m, d, d)`` of a batch of 2x2 or 3x3 matrices: adjugate (cofactors) over determinant."""
    if S.shape[-1] == 2:
        a, b, c, d = S[:, 0, 0], S[:, 0, 1], S[:, 1, 0], S[:, 1, 1]
        adj = np.stack([np.stack([d, -b], -1), np.stack([-c, a], -1)], -2)
        return adj / (a * d - b * c)[:, None, None]
    r0, r1, r2 = S[:, 0], S[:, 1], S[:, 2]
    adj_t = np.stack([np.cross(r1, r2), np.cross(r2, r0), np.cross(r0, r1)], -1)  # columns: cofactor rows
    det = np.einsum("ni,ni->n", r0, adj_t[:, :, 0])
    return adj_t / det[:, None, None]


def point_jacobians(p) -> np.ndarray:
    """d p / d delta ``(m, d, dof)`` of points ``p`` ``(m, d)`` under the left perturbation Exp(delta) p:
    [I, -[p]x] in 3-D, [I, perp(p)] with perp(p) = [-p_y, p_x] in 2-D."""
    m, d = p.shape
    if d == 2:
        J = np.zeros((m, 2, 3))
        J[:, 0, 0] = J[:, 1, 1] = 1.0
        J[:, 0, 2], J[:, 1, 2] = -p[:, 1], p[:, 0]
        return J
    J = np.zeros((m, 3, 6))
    J[:, [0, 1, 2], [0, 1, 2]] = 1.0
    x, y, z = p.T
    J[:, 0, 4], J[:, 0, 5] = z, -y
    J[:, 1, 3], J[:, 1, 5] = -z, x
    J[:, 2, 3], J[:, 2, 4] = y, -x
    return J


def exp_left(delta) -> np.ndarray:
    """The transform Exp(delta): ``(3, 3)`` of [x, y, theta], ``(4, 4)`` of [x, y, z, rx, ry, rz]."""
    delta = np.asarray(delta, dtype=float)
    if delta.shape == (3,):
        return se2.to_matrix(se2.exp(delta))
    return se3.exp(delta)


def log_left(T) -> np.ndarray:
    """The inverse of ``exp_left``: delta with Exp(delta) = T, for a (3, 3) or (4, 4) transform."""
    T = np.asarray(T, dtype=float)
    if T.shape == (3, 3):
        return se2.log(se2.from_matrix(T))
    return se3.log(T)


def _small(step, tol_translation, tol_rotation) -> bool:
    d = step.shape[0] - 1
    if d == 2:
        angle = abs(np.arctan2(step[1, 0], step[0, 0]))
    else:
        angle = float(np.linalg.norm(se3.log(step)[3:]))
    return float(np.linalg.norm(step[:d, d])) < tol_translation and angle < tol_rotation
