"""Sparse Gauss-Newton and Levenberg-Marquardt over factor batches (see ``factors``).

The normal equations H dx = -g, H = sum J^T W Omega J and g = sum J^T W Omega e (W the robust kernel's
weights, 1 without one), are assembled into the lower triangle of H, whose sparsity pattern and CHOLMOD
symbolic factorization are computed once per solve (``linear`` has the measurements that chose CHOLMOD);
fixed poses (the gauge) are left out of the system. Levenberg-Marquardt damps with lambda diag(H)
(Marquardt's scaling) and adapts lambda by the gain ratio (Nielsen's rule); ``gn-lm`` runs undamped
Gauss-Newton steps first and Levenberg-Marquardt from the cheapest of them. The cost is the chi-square sum
sum rho(e^T Omega e) (GTSAM's ``error`` is half of it without a kernel).

A solve that diverges raises ``DivergenceError`` (a failed run, not a user's mistake): a factor whose
chi-square is negative or a Hessian with a negative diagonal entry (below -1e-9 |Omega|_F |e|^2, or -1e-9
times the largest diagonal entry, past rounding: an information matrix is indefinite, so the cost is
unbounded below and every "optimum" is garbage), a cost that is not finite at the start or at an
accepted iterate, or an undamped Gauss-Newton run (``method="gn"``) whose cost climbs past ``_DIVERGED``
times its cheapest iterate. Levenberg-Marquardt rejects a trial step of non-finite cost and damps more.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cvxopt
import numpy as np
from cvxopt import cholmod

from ...errors import DivergenceError, InputError
from .factors import POSE, Values, chi2
from .kernels import Kernel
from .linear import solve_factor

__all__ = ["METHODS", "Marginals", "Solution", "marginals", "optimize", "total_cost"]

METHODS = ("lm", "gn", "gn-lm")
# a Gauss-Newton phase whose cost climbs past this multiple of its cheapest iterate has diverged
_DIVERGED = 1e3


@dataclass(frozen=True)
class Solution:
    """An optimization's outcome: the optimized ``values``, chi-square costs before and after, the
    iterations (linearizations), whether the relative decrease fell below the tolerance, and the cost after
    each iteration."""

    values: Values
    initial_cost: float
    cost: float
    iterations: int
    converged: bool
    history: tuple[float, ...]


def optimize(
    factors: Sequence,
    values: Values,
    *,
    fixed: Sequence[int] = (0,),
    method: str = "lm",
    kernel: Kernel | None = None,
    max_iterations: int = 100,
    rel_tol: float = 1e-6,
    gn_iterations: int = 25,
    warm_kernel: Kernel | None = None,
) -> Solution:
    """Minimize sum rho(e^T Omega e) over ``factors`` from ``values``, holding the poses ``fixed`` constant.

    ``method`` ``"lm"`` (Levenberg-Marquardt), ``"gn"`` (Gauss-Newton, undamped) or ``"gn-lm"``: at most
    ``gn_iterations`` undamped Gauss-Newton steps, which may raise the cost on their way (on landmark graphs
    such as Victoria Park they leave the basin of the first-sighting initialization that a monotone method
    stays in), then Levenberg-Marquardt from the cheapest of the iterates and the start, so that the result
    is never worse than Levenberg-Marquardt's starting point. Stops when an accepted step lowers the cost by
    less than ``rel_tol`` of it, or after ``max_iterations`` linearizations in all.

    ``warm_kernel``: first minimize with this robust kernel, then from its optimum with ``kernel``
    (graduated non-convexity in two steps). A redescending kernel (Cauchy) lets the many grossly
    inconsistent sightings of a first-sighting initialization pull little until the trajectory agrees with
    them: on Victoria Park the final chi-square falls from 68385 (gn-lm alone) to 4678. ``history`` holds
    the warm phase's robust costs, then the final phase's.
    """
    if method not in METHODS:
        raise InputError(f"method must be one of {METHODS}, got {method!r}")
    if max_iterations < 1:
        raise InputError(f"max_iterations must be at least 1, got {max_iterations!r}")
    system = _System(factors, values, fixed)
    initial = system.linearize(values, kernel)[0]
    _check_cost(initial, "at the initial values")
    iterations, history = 0, []
    if warm_kernel is not None:
        values, _, iterations, _, history = _run(
            system, values, warm_kernel, method, max_iterations, rel_tol, gn_iterations
        )
    values, cost, it, converged, tail = _run(
        system, values, kernel, method, max(1, max_iterations - iterations), rel_tol, gn_iterations
    )
    return Solution(values, float(initial), float(cost), iterations + it, converged, tuple(history + tail))


def _run(system, values, kernel, method, max_iterations, rel_tol, gn_iterations):
    """One optimization of ``method`` (``optimize``): (values, cost, iterations, converged, history)."""
    cost, lin = system.linearize(values, kernel)
    if method == "gn":
        values, cost, lin, iterations, converged, history = _gauss_newton(
            system, values, cost, lin, kernel, max_iterations, rel_tol, strict=True
        )
        return values, cost, iterations, converged, history
    if method == "lm":
        return _levenberg_marquardt(system, values, cost, lin, kernel, max_iterations, rel_tol)
    gn = _gauss_newton(
        system, values, cost, lin, kernel, min(gn_iterations, max_iterations), rel_tol, strict=False
    )
    values, cost, lin = gn[0], gn[1], gn[2]
    rest = max_iterations - gn[3]
    if rest <= 0:
        return values, cost, gn[3], gn[4], gn[5]
    values, cost, it, converged, tail = _levenberg_marquardt(system, values, cost, lin, kernel, rest, rel_tol)
    return values, cost, gn[3] + it, converged, gn[5] + tail


def _gauss_newton(system, values, cost, lin, kernel, max_iterations, rel_tol, *, strict):
    """Undamped Gauss-Newton steps until the relative change of the cost falls below ``rel_tol``: (values,
    cost, linearization, iterations, converged, history) of the last iterate, or with ``strict`` False of
    the cheapest one (the start included), stopping at a singular system or a cost above ``_DIVERGED``
    times the cheapest."""
    best = (values, cost, lin)
    history, converged, iterations = [], False, 0
    while iterations < max_iterations and not converged:
        H, g = system.normal_equations(lin, kernel)
        F = system.factorize(H)
        if F is None:
            if strict:
                raise InputError("Gauss-Newton met a singular system: use method='lm'")
            break
        iterations += 1
        new_values = system.retract(values, solve_factor(F, -g))
        new_cost, lin = system.linearize(new_values, kernel)
        if not strict and not new_cost < _DIVERGED * best[1]:  # diverging (or not finite): stop here
            history.append(best[1])
            break
        if strict:
            where = f"after Gauss-Newton iteration {iterations}"
            _check_cost(new_cost, where)
            if new_cost > _DIVERGED * best[1]:
                raise DivergenceError(
                    f"Gauss-Newton diverged: the cost grew from {best[1]:.6g} to {new_cost:.6g} {where}"
                )
        converged = abs(cost - new_cost) <= rel_tol * max(cost, 1e-300)
        values, cost = new_values, new_cost
        if strict or cost < best[1]:
            best = (values, cost, lin)
        history.append(best[1])
    return (*best, iterations, converged, history)


def _levenberg_marquardt(system, values, cost, lin, kernel, max_iterations, rel_tol):
    """Levenberg-Marquardt with Marquardt's diagonal scaling and Nielsen's update of lambda: (values, cost,
    iterations, converged, history)."""
    lam, nu = 1e-9, 2.0
    history, converged, iterations = [], False, 0
    while iterations < max_iterations and not converged:
        iterations += 1
        H, g = system.normal_equations(lin, kernel)
        diag = np.maximum(H[system.diag], 1e-12)
        while True:
            damped = H.copy()
            damped[system.diag] += lam * diag
            F = system.factorize(damped)
            if F is not None:
                dx = solve_factor(F, -g)
                new_values = system.retract(values, dx)
                new_cost, new_lin = system.linearize(new_values, kernel)
                # the model's decrease -(2 g.dx + dx.H dx), with (H + lam D) dx = -g
                predicted = lam * dx @ (diag * dx) - g @ dx
                if new_cost < cost and predicted > 0:
                    _check_cost(new_cost, f"after Levenberg-Marquardt iteration {iterations}")
                    rho = (cost - new_cost) / predicted
                    lam *= max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3)
                    nu = 2.0
                    converged = cost - new_cost <= rel_tol * cost
                    values, cost, lin = new_values, new_cost, new_lin
                    break
            lam *= nu
            nu *= 2.0
            if lam > 1e12:
                converged = True
                break
        history.append(cost)
    return values, cost, iterations, converged, history


def _check_cost(cost: float, where: str) -> None:
    """Raise DivergenceError unless ``cost`` is finite."""
    if not np.isfinite(cost):
        raise DivergenceError(f"the cost is not finite ({cost}) {where}: the solve diverged")


@dataclass(frozen=True)
class Marginals:
    """Marginal covariances at a solution, H^-1's diagonal blocks (the cost being the chi-square, H is the
    Hessian of the negative log-likelihood): ``poses`` (k, d, d) in the poses' tangent (``factors``
    module: world-frame [x, y, theta] in 2-D, body-frame [rho, phi] in 3-D) [m^2, m rad, rad^2], zero for a
    fixed pose; ``points`` (m, 2, 2) or (m, 3, 3) [m^2]."""

    poses: np.ndarray
    points: np.ndarray


def marginals(
    factors: Sequence,
    values: Values,
    *,
    poses: Sequence[int] = (),
    points: Sequence[int] = (),
    fixed: Sequence[int] = (0,),
    kernel: Kernel | None = None,
) -> Marginals:
    """The marginal covariances of the chosen ``poses`` and ``points`` (indices into ``values``) with the
    ``fixed`` poses held: one Cholesky factorization of H at ``values`` and a solve for only the chosen
    columns, so the cost grows with their number, not with the graph's."""
    system = _System(factors, values, fixed)
    poses = np.asarray(poses, dtype=np.int64).ravel()
    points = np.asarray(points, dtype=np.int64).ravel()
    if np.any((poses < 0) | (poses >= len(values.poses))):
        raise InputError(f"pose indices must lie in [0, {len(values.poses)}), got {poses.tolist()}")
    if np.any((points < 0) | (points >= len(values.points))):
        raise InputError(f"point indices must lie in [0, {len(values.points)}), got {points.tolist()}")
    d = system.d
    free = system.free[poses]
    p = system.point_dof
    starts = np.concatenate([system.pose_col[poses[free]], system.n_pose_cols + p * points])
    sizes = np.concatenate([np.full(int(free.sum()), d), np.full(len(points), p)])
    cols = np.concatenate([s + np.arange(k) for s, k in zip(starts, sizes, strict=True)]).astype(np.int64)
    F = system.factorize(system.normal_equations(system.linearize(values, kernel)[1], kernel)[0])
    if F is None:
        raise InputError("the information matrix is not positive definite at these values")
    E = np.zeros((system.n, len(cols)))
    E[cols, np.arange(len(cols))] = 1.0
    X = solve_factor(F, E)[cols]
    nf, m, k = int(free.sum()), len(points), int(free.sum()) * d
    pose_cov = np.zeros((len(poses), d, d))
    pose_cov[free] = X[:k, :k].reshape(nf, d, nf, d)[np.arange(nf), :, np.arange(nf), :]
    point_cov = X[k:, k:].reshape(m, p, m, p)[np.arange(m), :, np.arange(m), :]
    return Marginals(pose_cov, point_cov)


def total_cost(factors: Sequence, values: Values, kernel: Kernel | None = None) -> float:
    """sum rho(e^T Omega e) over every factor (the plain chi-square sum without a kernel)."""
    total = 0.0
    for f in factors:
        s = chi2(f, values)
        total += float(np.sum(s if kernel is None else kernel.rho(s)))
    return total


class _System:
    """The column layout (free poses, then points) and the lower triangle of H for one set of factors: its
    sparsity pattern, the scatter of every factor block's entries into it and CHOLMOD's symbolic
    factorization are computed once; each linearization only fills values."""

    def __init__(self, factors, values: Values, fixed):
        self.factors = [f for f in factors if len(f.keys)]
        self.information_norms = [np.linalg.norm(f.information, axis=(1, 2)) for f in self.factors]
        n_poses, n_points = len(values.poses), len(values.points)
        d = values.pose_dof
        fixed = np.asarray(fixed, dtype=np.int64).ravel()
        if np.any((fixed < 0) | (fixed >= n_poses)):
            raise InputError(f"fixed pose indices must lie in [0, {n_poses}), got {fixed.tolist()}")
        free = np.ones(n_poses, dtype=bool)
        free[fixed] = False
        pose_col = np.full(n_poses, -1, dtype=np.int64)
        pose_col[free] = np.arange(int(free.sum())) * d
        self.n_pose_cols = int(free.sum()) * d
        self.point_dof = k = values.points.shape[1]
        point_col = self.n_pose_cols + np.arange(n_points, dtype=np.int64) * k
        self.n = self.n_pose_cols + k * n_points
        self.pose_col, self.d, self.free = pose_col, d, free
        for f in self.factors:
            for a, kind in enumerate(f.kinds):
                top = n_poses if kind == POSE else n_points
                if f.keys[:, a].min() < 0 or f.keys[:, a].max() >= top:
                    raise InputError(f"{type(f).__name__}: a key indexes past the {top} {kind}s")
        # each factor's Jacobians side by side, (E, r, D): its block J^T Omega J (E, D, D) has global rows
        # and columns ``idx`` (E, D); the entries kept are those of free variables on or below the diagonal,
        # numbered column-major (c n + r), CHOLMOD's order
        self.blocks = []
        linear, gidx = [], []
        for f in self.factors:
            cols = []
            for a, kind in enumerate(f.kinds):
                start = (pose_col if kind == POSE else point_col)[f.keys[:, a], None]
                cols.append(np.where(start >= 0, start + np.arange(d if kind == POSE else k), -1))
            idx = np.concatenate(cols, axis=1)
            rr, cc = idx[:, :, None], idx[:, None, :]
            keep = ((rr >= cc) & (cc >= 0)).ravel()
            gkeep = (idx >= 0).ravel()
            linear.append((cc * self.n + rr).ravel()[keep])
            gidx.append(idx.ravel()[gkeep])
            self.blocks.append((np.flatnonzero(keep), np.flatnonzero(gkeep)))
        linear = np.concatenate(linear) if linear else np.zeros(0, dtype=np.int64)
        linear, self.inverse = np.unique(linear, return_inverse=True)
        col, row = np.divmod(linear, self.n)
        self.n_entries = len(linear)
        self.diag = np.flatnonzero(row == col)
        self.gidx = np.concatenate(gidx) if gidx else np.zeros(0, dtype=np.int64)
        if len(self.diag) != self.n:
            raise InputError("the graph leaves a variable unconstrained (not connected to the fixed poses)")
        self.matrix = cvxopt.spmatrix(1.0, row.tolist(), col.tolist(), (self.n, self.n))
        self.symbolic = cholmod.symbolic(self.matrix, uplo="L")

    def linearize(self, values: Values, kernel: Kernel | None):
        """The cost sum rho(e^T Omega e) at ``values`` and every factor's (e, Jacobians, chi-squares)."""
        total, lin = 0.0, []
        for f, norm in zip(self.factors, self.information_norms, strict=True):
            e, J = f.linearize(values)
            s = np.einsum("ni,nij,nj->n", e, f.information, e)
            negative = s < -1e-9 * norm * np.einsum("ni,ni->n", e, e)
            if np.any(negative):
                k = int(np.argmax(negative))
                raise DivergenceError(
                    f"{type(f).__name__} factor {k} (keys {f.keys[k].tolist()}) has a negative chi-square "
                    f"{s[k]:.6g}: its information matrix is indefinite, so the cost has no lower bound"
                )
            total += float(np.sum(s if kernel is None else kernel.rho(s)))
            lin.append((e, J, s))
        return total, lin

    def normal_equations(self, lin, kernel: Kernel | None):
        """The lower triangle of H (its entries in the pattern's order) and g (n,) from ``linearize``'s
        factors."""
        data, grad = [], []
        for f, (keep, gkeep), (e, J, s) in zip(self.factors, self.blocks, lin, strict=True):
            omega = f.information if kernel is None else f.information * kernel.weight(s)[:, None, None]
            Jc = np.concatenate(J, axis=2)
            JtO = np.swapaxes(Jc, 1, 2) @ omega
            data.append((JtO @ Jc).reshape(-1)[keep])
            grad.append((JtO @ e[:, :, None]).reshape(-1)[gkeep])
        H = np.bincount(self.inverse, weights=np.concatenate(data), minlength=self.n_entries)
        g = np.bincount(self.gidx, weights=np.concatenate(grad), minlength=self.n)
        d = H[self.diag]
        if np.any(d < -1e-9 * np.max(np.abs(d))):
            raise DivergenceError(
                f"the Hessian has a negative diagonal entry ({d.min():.6g}, column {int(np.argmin(d))}): an "
                "information matrix is indefinite, so the cost has no lower bound"
            )
        return H, g

    def factorize(self, H: np.ndarray):
        """CHOLMOD's numeric Cholesky factor of the lower-triangle entries ``H``, reusing the symbolic
        analysis; None where H is not positive definite."""
        self.matrix.V = cvxopt.matrix(H)
        F = self.symbolic
        try:
            cholmod.numeric(self.matrix, F)
        except ArithmeticError:
            return None
        return F

    def retract(self, values: Values, dx: np.ndarray) -> Values:
        dp = np.zeros((len(values.poses), self.d))
        dp[self.free] = dx[: self.n_pose_cols].reshape(-1, self.d)
        return values.retract(dp, dx[self.n_pose_cols :].reshape(-1, self.point_dof))
