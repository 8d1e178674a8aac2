"""Sparse Gauss-Newton and Levenberg-Marquardt over factor batches (see ``factors``).

The normal equations H dx = -g, H = sum J^T W Omega J and g = sum J^T W Omega e (W the robust kernel's
weights, 1 without one), are assembled into a scipy CSR matrix whose sparsity pattern is computed once per
solve; fixed poses (the gauge) are left out of the system. Levenberg-Marquardt damps with lambda diag(H)
(Marquardt's scaling) and adapts lambda by the gain ratio (Nielsen's rule). The cost is the chi-square sum
sum rho(e^T Omega e) (GTSAM's ``error`` is half of it without a kernel).

The linear solver is scipy's SuperLU (``splu``) in symmetric mode. Measured on H of M3500 (n = 10497) and
sphere2500 (n = 14994), one factorization and solve: splu COLAMD 83 / 905 ms, splu symmetric mode with
MMD(H + H^T) 59 / 307 ms, spsolve 80 / 711 ms, CHOLMOD through cvxopt 58 / 147 ms, qdldl 50 / 626 ms,
cholespy 99 / 439 ms. CHOLMOD would halve the 3-D solves but adds cvxopt; splu needs nothing new.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ...errors import InputError
from .factors import POSE, Values
from .kernels import Kernel

METHODS = ("lm", "gn")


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
) -> Solution:
    """Minimize sum rho(e^T Omega e) over ``factors`` from ``values``, holding the poses ``fixed`` constant.

    ``method`` ``"lm"`` (Levenberg-Marquardt) or ``"gn"`` (Gauss-Newton, undamped). Stops when an accepted
    step lowers the cost by less than ``rel_tol`` of it, or after ``max_iterations`` linearizations.
    """
    if method not in METHODS:
        raise InputError(f"method must be one of {METHODS}, got {method!r}")
    if max_iterations < 1:
        raise InputError(f"max_iterations must be at least 1, got {max_iterations!r}")
    system = _System(factors, values, fixed)
    cost = system.cost(values, kernel)
    initial, history = cost, []
    lam, nu = 1e-5, 2.0
    converged = False
    iterations = 0
    while iterations < max_iterations and not converged:
        iterations += 1
        H, g = system.normal_equations(values, kernel)
        if method == "gn":
            dx = _solve(H, -g)
            new_values = system.retract(values, dx)
            new_cost = system.cost(new_values, kernel)
            converged = abs(cost - new_cost) <= rel_tol * max(cost, 1e-300)
            values, cost = new_values, new_cost
        else:
            diag = np.maximum(H.diagonal(), 1e-9)
            while True:
                dx = _solve(H + sp.diags(lam * diag, format="csr"), -g)
                new_values = system.retract(values, dx)
                new_cost = system.cost(new_values, kernel)
                predicted = -(2.0 * g @ dx + dx @ (H @ dx))
                if new_cost < cost and predicted > 0:
                    rho = (cost - new_cost) / predicted
                    lam *= max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3)
                    nu = 2.0
                    converged = cost - new_cost <= rel_tol * cost
                    values, cost = new_values, new_cost
                    break
                lam *= nu
                nu *= 2.0
                if lam > 1e12:
                    converged = True
                    break
        history.append(cost)
    return Solution(values, float(initial), float(cost), iterations, converged, tuple(history))


def total_cost(factors: Sequence, values: Values, kernel: Kernel | None = None) -> float:
    """sum rho(e^T Omega e) over every factor (the plain chi-square sum without a kernel)."""
    return _System(factors, values, ()).cost(values, kernel)


def _solve(H, b):
    """x of H x = b for symmetric positive definite H: SuperLU in symmetric mode (diagonal pivots, minimum
    degree ordering of H + H^T), 1.4x (M3500) to 3x (sphere2500) faster than its default COLAMD."""
    lu = spla.splu(
        H.tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True}
    )
    return lu.solve(b)


class _System:
    """The column layout (free poses, then points) and the sparsity pattern of H for one set of factors."""

    def __init__(self, factors, values: Values, fixed):
        self.factors = [f for f in factors if len(f.keys)]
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
        point_col = self.n_pose_cols + np.arange(n_points, dtype=np.int64) * 2
        self.n = self.n_pose_cols + 2 * n_points
        self.pose_col, self.d, self.free = pose_col, d, free
        for f in self.factors:
            for a, kind in enumerate(f.kinds):
                top = n_poses if kind == POSE else n_points
                if f.keys[:, a].min() < 0 or f.keys[:, a].max() >= top:
                    raise InputError(f"{type(f).__name__}: a key indexes past the {top} {kind}s")
        self.blocks = []
        rows, cols, gidx = [], [], []
        for f in self.factors:
            starts = [
                ((pose_col if kind == POSE else point_col)[f.keys[:, a]], d if kind == POSE else 2)
                for a, kind in enumerate(f.kinds)
            ]
            gsel = []
            for s, da in starts:
                r = s[:, None] + np.arange(da)
                ok = (s >= 0)[:, None] & np.ones(da, dtype=bool)
                gsel.append(ok.ravel())
                gidx.append(r[ok])
            pairs = []
            for a, (sa, da) in enumerate(starts):
                for b, (sb, db) in enumerate(starts):
                    ok = ((sa >= 0)[:, None, None] & (sb >= 0)[:, None, None]) & np.ones((da, db), dtype=bool)
                    rr = np.broadcast_to(sa[:, None, None] + np.arange(da)[:, None], ok.shape)
                    cc = np.broadcast_to(sb[:, None, None] + np.arange(db)[None, :], ok.shape)
                    rows.append(rr[ok])
                    cols.append(cc[ok])
                    pairs.append((a, b, ok.ravel()))
            self.blocks.append((pairs, gsel))
        rows = np.concatenate(rows) if rows else np.zeros(0, dtype=np.int64)
        cols = np.concatenate(cols) if cols else np.zeros(0, dtype=np.int64)
        linear, self.inverse = np.unique(rows * self.n + cols, return_inverse=True)
        r_u, self.col_u = np.divmod(linear, self.n)
        self.indptr = np.searchsorted(r_u, np.arange(self.n + 1))
        self.n_entries = len(linear)
        self.gidx = np.concatenate(gidx) if gidx else np.zeros(0, dtype=np.int64)
        if np.any(np.diff(self.indptr) == 0):
            raise InputError("the graph leaves a variable unconstrained (not connected to the fixed poses)")

    def cost(self, values: Values, kernel: Kernel | None) -> float:
        total = 0.0
        for f in self.factors:
            e, _ = f.linearize(values)
            s = np.einsum("ni,nij,nj->n", e, f.information, e)
            total += float(np.sum(s if kernel is None else kernel.rho(s)))
        return total

    def normal_equations(self, values: Values, kernel: Kernel | None):
        data, grad = [], []
        for f, (pairs, gsel) in zip(self.factors, self.blocks, strict=True):
            e, J = f.linearize(values)
            omega = f.information
            if kernel is not None:
                s = np.einsum("ni,nij,nj->n", e, omega, e)
                omega = omega * kernel.weight(s)[:, None, None]
            OJ = [omega @ Jb for Jb in J]
            Oe = np.einsum("nij,nj->ni", omega, e)
            for a, b, ok in pairs:
                data.append(np.einsum("nra,nrb->nab", J[a], OJ[b]).ravel()[ok])
            for Ja, ok in zip(J, gsel, strict=True):
                grad.append(np.einsum("nra,nr->na", Ja, Oe).ravel()[ok])
        vals = np.bincount(self.inverse, weights=np.concatenate(data), minlength=self.n_entries)
        H = sp.csr_matrix((vals, self.col_u, self.indptr), shape=(self.n, self.n))
        g = np.bincount(self.gidx, weights=np.concatenate(grad), minlength=self.n)
        return H, g

    def retract(self, values: Values, dx: np.ndarray) -> Values:
        dp = np.zeros((len(values.poses), self.d))
        dp[self.free] = dx[: self.n_pose_cols].reshape(-1, self.d)
        return values.retract(dp, dx[self.n_pose_cols :].reshape(-1, 2))
