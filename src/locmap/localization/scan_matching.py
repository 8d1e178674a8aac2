"""Correlative scan-to-map matching (Olson, "Real-time correlative scan matching", ICRA 2009) on a
likelihood field, and the models that make its result the measurement of an EKF.

The score of a pose is the sum over the scan's points of the field's log p at the point's cell (the
likelihood-field beam model, ``mapping.occupancy_fields``). The search covers a window of translations (in
steps of one cell) and headings (in steps small enough that the farthest point moves by at most one cell)
around a guess, exhaustively but in two resolutions: each coarse node stands for ``factor`` x ``factor``
translations, scored on the table max-pooled over that block, an upper bound of every fine score it holds;
nodes are expanded best bound first until the best fine score beats the next bound (branch and bound, so the
result is the exhaustive search's maximum). The pose and its covariance are then the mean and covariance of
exp(score) over the fine neighbourhood of the maximum (Olson's Section IV), which also gives sub-cell
resolution.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..geometry import se2
from ..geometry.angles import wrap
from ..mapping.occupancy_fields import LikelihoodField

__all__ = ["WINDOW", "IncrementModel", "Match", "PoseMeasurement", "correlative_match"]

WINDOW = (0.3, 0.3, math.radians(10.0))  # default search half widths: x, y [m], theta [rad]


@dataclass(frozen=True)
class Match:
    """A scan-to-map match: ``pose`` (3,) [m, m, rad] of the sensor in the map, its ``cov`` (3, 3), the best
    ``score`` (sum of log p), the number of points scored and of fine poses evaluated."""

    pose: np.ndarray
    cov: np.ndarray
    score: float
    points: int
    evaluated: int


def correlative_match(field: LikelihoodField, points, guess, *, window=WINDOW,
                      factor: int = 4, angle_step: float | None = None) -> Match:  # fmt: skip
    """The pose maximizing the field's score of ``points`` (M, 2) [m, sensor frame] within ``window`` (half
    widths x, y [m], theta [rad]) of ``guess`` (3,), by the two-resolution search of the module docstring
    (``factor`` fine cells per coarse node side; ``angle_step`` [rad] defaults to resolution / farthest
    point)."""
    pts = np.asarray(points, dtype=float)
    guess = np.asarray(guess, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) == 0 or guess.shape != (3,):
        raise InputError(f"need points (M >= 1, 2) and guess (3,), got {pts.shape} and {guess.shape}")
    res = field.resolution
    far = float(np.max(np.hypot(pts[:, 0], pts[:, 1])))
    step = angle_step or res / max(far, res)
    thetas = guess[2] + step * np.arange(-math.ceil(window[2] / step), math.ceil(window[2] / step) + 1)
    half = np.array([math.ceil(window[1] / res), math.ceil(window[0] / res)])  # rows (y), columns (x)
    nodes = -(-(2 * half + 1) // factor)  # coarse nodes per axis
    tables = _Tables(field, nodes * factor, factor)
    base = np.stack([tables.cells(pts, np.array([guess[0], guess[1], th]), half) for th in thetas])
    bounds = tables.coarse_scores(base, nodes)  # (A, ni, nj)
    order = np.argsort(bounds, axis=None)[::-1]
    best, best_at, evaluated = -np.inf, None, 0
    for flat in order:
        if bounds.flat[flat] <= best:
            break
        a, ni, nj = np.unravel_index(flat, bounds.shape)
        fine = tables.fine_block(base[a], ni * factor, nj * factor, factor)
        evaluated += fine.size
        if fine.max() > best:
            di, dj = np.unravel_index(np.argmax(fine), fine.shape)
            best, best_at = float(fine.max()), (a, ni * factor + di, nj * factor + dj)
    pose, cov = _moments(tables, base, thetas, best_at, guess, half, res)
    return Match(pose, cov, best, len(pts), evaluated)


class _Tables:
    """The fine table (log p) padded with the off-map value beyond the window's reach, and its copy
    max-pooled over factor x factor blocks for the coarse bounds."""

    def __init__(self, field: LikelihoodField, span, factor: int):
        self.span = int(np.max(span)) + factor
        self.pad, self.field, self.factor = self.span + 1, field, factor
        self.fine = np.pad(field.log_p, self.pad, constant_values=field.log_p_outside)
        self.coarse = _forward_max(_forward_max(self.fine, factor, 0), factor, 1)

    def cells(self, pts, pose, half) -> np.ndarray:
        """Padded-table cells (M, 2) (row, column) of the points at ``pose`` shifted by -half cells (the
        window's first translation); points off the map land in the padding, which reads the off-map value
        for every translation."""
        world = se2.transform_points(pose, pts)
        ji = np.floor((world - self.field.origin) / self.field.resolution).astype(np.int64)
        cells = ji[:, ::-1] + self.pad - half
        return np.clip(cells, 0, np.array(self.fine.shape) - 1 - self.span)

    def coarse_scores(self, base, nodes) -> np.ndarray:
        """Upper bounds (A, ni, nj) of the nodes of every heading ``base`` (A, M, 2) holds."""
        i = base[:, :, 0, None, None] + self.factor * np.arange(nodes[0])[:, None]
        j = base[:, :, 1, None, None] + self.factor * np.arange(nodes[1])[None, :]
        return self.coarse[i, j].sum(axis=1)

    def fine_block(self, cells, i0: int, j0: int, size: int) -> np.ndarray:
        """Exact scores (size, size) of the translations (i0 + di, j0 + dj), 0 <= di, dj < size."""
        i = cells[:, 0, None, None] + i0 + np.arange(size)[:, None]
        j = cells[:, 1, None, None] + j0 + np.arange(size)[None, :]
        return self.fine[np.clip(i, 0, self.fine.shape[0] - 1), np.clip(j, 0, self.fine.shape[1] - 1)].sum(
            axis=0
        )


def _forward_max(a, f: int, axis: int) -> np.ndarray:
    """out[c] = max(a[c], ..., a[c + f - 1]) along ``axis`` (the end repeats its last value)."""
    out = a.copy()
    n = a.shape[axis]
    for d in range(1, f):
        head = [slice(None)] * a.ndim
        tail = [slice(None)] * a.ndim
        head[axis], tail[axis] = slice(0, n - d), slice(d, n)
        out[tuple(head)] = np.maximum(out[tuple(head)], a[tuple(tail)])
    return out


def _moments(tables, base, thetas, at, guess, half, res):
    """Mean and covariance of exp(score) over the 5 x 5 x 3 fine poses about the best one."""
    a, i, j = at
    poses, scores = [], []
    for da in (-1, 0, 1):
        k = min(max(a + da, 0), len(thetas) - 1)
        block = tables.fine_block(base[k], i - 2, j - 2, 5)
        di, dj = np.meshgrid(np.arange(-2, 3), np.arange(-2, 3), indexing="ij")
        x = guess[0] + (j + dj - half[1]) * res
        y = guess[1] + (i + di - half[0]) * res
        poses.append(np.column_stack([x.ravel(), y.ravel(), np.full(25, thetas[k])]))
        scores.append(block.ravel())
    poses, scores = np.concatenate(poses), np.concatenate(scores)
    w = np.exp(scores - scores.max())
    w /= w.sum()
    mean = w @ poses
    mean[2] = math.atan2(w @ np.sin(poses[:, 2]), w @ np.cos(poses[:, 2]))
    d = poses - mean
    d[:, 2] = wrap(d[:, 2])
    cov = (d * w[:, None]).T @ d
    # the lattice's own quantization: a uniform error over one cell and one heading step
    step = thetas[1] - thetas[0] if len(thetas) > 1 else 0.0
    return mean, cov + np.diag([res**2 / 12.0, res**2 / 12.0, step**2 / 12.0])


@dataclass(frozen=True)
class IncrementModel:
    """x' = x (+) u: a planar pose moved by an increment u = (dx, dy, dtheta) in its own frame (the EKF's
    motion model), with analytic Jacobians F = d x'/dx, G = d x'/du (``se2.compose_jacobians``)."""

    def f(self, x, u) -> np.ndarray:
        return se2.compose(x, u)

    def jacobians(self, x, u) -> tuple[np.ndarray, np.ndarray]:
        return se2.compose_jacobians(x, u)


@dataclass(frozen=True)
class PoseMeasurement:
    """z = x: a matched pose as the EKF's measurement (H = I), the heading residual wrapped."""

    def h(self, x) -> np.ndarray:
        return np.asarray(x, dtype=float)

    def jacobian(self, x) -> np.ndarray:
        return np.eye(3)

    def residual(self, z, zhat) -> np.ndarray:
        r = np.asarray(z, dtype=float) - zhat
        r[..., 2] = wrap(r[..., 2])
        return r
