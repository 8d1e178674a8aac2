"""A planar pose-landmark graph built as measurements arrive, solved in batch or online in sliding windows.

``GraphBuilder`` integrates odometry increments into the relative motion since the last keyframe, with its
covariance propagated through the motion model's Jacobians, closes it into a ``Between2D`` factor when a
keyframe is taken, and adds a ``BearingRange2D`` factor per landmark reading from the current keyframe
(a landmark starting at its first sighting, through the inverse measurement model). Pose 0 is the map frame's
origin and is held fixed (the gauge).

``solve_window`` relinearizes only the newest keyframes: it optimizes the last ``window`` keyframe poses and
every landmark they see, with all the factors on those variables; the other poses in those factors are held at
their current estimates (conditioning on the past rather than marginalizing it), so one update costs what the
window and its landmarks' sightings cost, not the whole graph. ``solve_all`` is the batch solve.
"""

from __future__ import annotations

import numpy as np

from ...errors import InputError
from ...geometry.angles import wrap
from . import factors as fx
from .solver import Solution, optimize

__all__ = ["GraphBuilder", "ODOMETRY_FLOOR", "solve_all", "solve_window"]

# floor on the odometry covariance's diagonal [m^2, rad^2]: a robot at rest still gives a finite information
ODOMETRY_FLOOR = 1e-8


class GraphBuilder:
    """A growing pose-landmark graph: keyframe poses (N, 3) [m, rad] in the map frame (pose 0 at ``pose0``),
    landmarks (L, 2) [m] under their ids, and the factors between them."""

    def __init__(self, pose0=(0.0, 0.0, 0.0)):
        pose0 = np.asarray(pose0, dtype=float)
        if pose0.shape != (3,) or not np.all(np.isfinite(pose0)):
            raise InputError(f"pose0 must be a finite [x, y, theta], got shape {pose0.shape}")
        self.poses = [pose0.copy()]
        self.times: list[float] = []
        self.points: list[np.ndarray] = []
        self.landmark_ids: list[int] = []
        self._row: dict[int, int] = {}
        self._between: tuple[list, list, list] = ([], [], [])  # keys, measurements, information
        self._sightings: tuple[list, list, list] = ([], [], [])
        self._rel, self._cov = np.zeros(3), np.zeros((3, 3))
        self._pending: list = []
        self._model = None
        self._arrays = [
            (np.zeros((0, 2), np.int64), np.zeros((0, 3)), np.zeros((0, 3, 3))),
            (np.zeros((0, 2), np.int64), np.zeros((0, 2)), np.zeros((0, 2, 2))),
        ]

    @property
    def current(self) -> np.ndarray:
        """The current pose estimate [x, y, theta]: the last keyframe composed with the pending motion."""
        self._integrate()
        return _compose(self.poses[-1], self._rel)

    def move(self, model, u, U) -> None:
        """Add one odometry increment ``u`` with covariance ``U`` of ``model`` (f and jacobians, as
        ``locmap.models.motion.Unicycle``: a planar model invariant to the pose it starts from) to the motion
        since the last keyframe: r' = f(r, u), Sigma' = F Sigma F^T + G U G^T (in the last keyframe's
        frame). Increments are integrated in batches when the motion is needed (``_integrate``)."""
        if self._model is not None and model is not self._model:
            self._integrate()
        self._model = model
        self._pending.append((np.asarray(u, dtype=float), np.asarray(U, dtype=float)))

    def _integrate(self) -> None:
        """The pending increments folded into the relative motion r and Sigma, vectorized: the body-frame
        increments d_k = f(0, u_k) and G_k = dF/du at 0 compose as r_k = r_(k-1) (+) d_k; a pose-invariant
        model has F_k = I + [-dy_k, dx_k, 0] in its heading column (dx, dy the world-frame step), so the
        Jacobian from step k to the end is I + [-(y_N - y_k), x_N - x_k, 0] in that column, and Sigma_N =
        Phi_0 Sigma_0 Phi_0^T + sum_k Phi_k G_k U_k G_k^T Phi_k^T."""
        if not self._pending:
            return
        u = np.array([p[0] for p in self._pending])
        U = np.array([p[1] for p in self._pending])
        self._pending = []
        zero = np.zeros((len(u), 3))
        d = self._model.f(zero, u)
        _, G = self._model.jacobians(zero, u)
        heading = self._rel[2] + np.concatenate([[0.0], np.cumsum(d[:, 2])])
        c, s = np.cos(heading[:-1]), np.sin(heading[:-1])
        Rk = np.zeros((len(u), 3, 3))
        Rk[:, 0, 0], Rk[:, 0, 1], Rk[:, 1, 0], Rk[:, 1, 1], Rk[:, 2, 2] = c, -s, s, c, 1.0
        step = np.einsum("nij,nj->ni", Rk[:, :2, :2], d[:, :2])
        xy = self._rel[:2] + np.cumsum(step, axis=0)
        end = xy[-1]
        Phi = np.tile(np.eye(3), (len(u), 1, 1))
        Phi[:, 0, 2] = -(end[1] - xy[:, 1])
        Phi[:, 1, 2] = end[0] - xy[:, 0]
        B = Phi @ Rk @ G
        phi0 = np.eye(3)
        phi0[0, 2], phi0[1, 2] = -(end[1] - self._rel[1]), end[0] - self._rel[0]
        self._cov = phi0 @ self._cov @ phi0.T + np.einsum("nij,njk,nlk->il", B, U, B)
        self._rel = np.array([end[0], end[1], wrap(heading[-1])])

    def keyframe(self, t: float) -> int:
        """Start a keyframe at the current pose at time ``t`` [s] (the first call names pose 0's time): the
        pending motion becomes a between factor with the information of its Log error (Sigma's translation
        block rotated into the measured relative frame). Returns the keyframe's pose index."""
        self._integrate()
        if not self.times:
            self.times.append(float(t))
            self._rel, self._cov = np.zeros(3), np.zeros((3, 3))
            return 0
        z = self._rel.copy()
        c, s = np.cos(z[2]), np.sin(z[2])
        A = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
        cov = A @ self._cov @ A.T + ODOMETRY_FLOOR * np.eye(3)
        keys, zs, infos = self._between
        keys.append((len(self.poses) - 1, len(self.poses)))
        zs.append(z)
        infos.append(np.linalg.inv(0.5 * (cov + cov.T)))
        self.poses.append(self.current)
        self.times.append(float(t))
        self._rel, self._cov = np.zeros(3), np.zeros((3, 3))
        return len(self.poses) - 1

    def observe(self, ids, Z, R) -> int:
        """Range-bearing readings ``Z`` (k, 2) [m, rad] of landmarks ``ids`` (k,) from the last keyframe, with
        noise covariance ``R`` (2, 2) of [range, bearing]; a new id starts a landmark at its inverse
        measurement. Returns the number of landmarks started."""
        ids = np.atleast_1d(np.asarray(ids, dtype=np.int64))
        Z = np.atleast_2d(np.asarray(Z, dtype=float))
        R = np.asarray(R, dtype=float)
        if Z.shape != (len(ids), 2) or R.shape != (2, 2):
            raise InputError(
                f"Z must be (k, 2) for k = {len(ids)} ids and R (2, 2), got {Z.shape}, {R.shape}"
            )
        info = np.linalg.inv(R[::-1, ::-1])  # the factor's order is [bearing, range]
        pose = self.poses[-1]
        k = len(self.poses) - 1
        new = 0
        keys, zs, infos = self._sightings
        for lid, (rng, bearing) in zip(ids.tolist(), Z.tolist(), strict=True):
            if lid not in self._row:
                self._row[lid] = len(self.points)
                self.landmark_ids.append(lid)
                a = pose[2] + bearing
                self.points.append(pose[:2] + rng * np.array([np.cos(a), np.sin(a)]))
                new += 1
            keys.append((k, self._row[lid]))
            zs.append((bearing, rng))
            infos.append(info)
        return new

    def values(self) -> fx.Values:
        return fx.Values(np.array(self.poses), np.array(self.points).reshape(-1, 2))

    def factors(self) -> tuple:
        """The factor batches (between, then bearing-range where there are sightings); the arrays are kept
        and only the factors added since the last call are converted."""
        out = []
        for n, (cls, lists) in enumerate(
            ((fx.Between2D, self._between), (fx.BearingRange2D, self._sightings))
        ):
            keys, zs, infos = lists
            done = self._arrays[n]
            if len(keys) > len(done[0]):
                k = len(done[0])
                done = tuple(
                    np.concatenate([a, np.array(new, dtype=a.dtype).reshape(-1, *a.shape[1:])])
                    for a, new in zip(done, (keys[k:], zs[k:], infos[k:]), strict=True)
                )
                self._arrays[n] = done
            if len(done[0]) or cls is fx.Between2D:
                out.append(cls(*done))
        return tuple(out)

    def set_values(self, values: fx.Values, poses=None, points=None) -> None:
        """Store optimized ``values``: all of them, or the rows ``poses`` and ``points`` of the graph."""
        poses = range(len(self.poses)) if poses is None else poses
        points = range(len(self.points)) if points is None else points
        for r, p in zip(poses, values.poses, strict=True):
            self.poses[r] = p
        for r, p in zip(points, values.points, strict=True):
            self.points[r] = p


def solve_all(builder: GraphBuilder, **options) -> Solution:
    """Optimize the whole graph (pose 0 fixed) from the builder's estimates and store the result;
    ``options`` go to ``optimize``."""
    solution = optimize(builder.factors(), builder.values(), fixed=(0,), **options)
    builder.set_values(solution.values)
    return solution


def solve_window(builder: GraphBuilder, window: int, **options) -> Solution | None:
    """Optimize the last ``window`` keyframe poses and the landmarks they see, the other poses of their
    factors held (module docstring), and store the result; None while the graph has no free pose.
    ``options`` go to ``optimize``."""
    if window < 1:
        raise InputError(f"window must be at least 1, got {window!r}")
    n = len(builder.poses)
    first = max(1, n - window)
    if first >= n:
        return None
    between, *rest = builder.factors()
    in_window = between.keys[:, 1] >= first
    batches = [(fx.Between2D, between, in_window)]
    marks = np.zeros(0, dtype=np.int64)
    if rest:
        seen = rest[0]
        marks = np.unique(seen.keys[seen.keys[:, 0] >= first, 1])
        batches.append((fx.BearingRange2D, seen, np.isin(seen.keys[:, 1], marks)))
    pose_rows = np.unique(np.concatenate([b.keys[m, 0] for _, b, m in batches] + [np.arange(first, n)]))
    values = builder.values()
    sub_values = fx.Values(values.poses[pose_rows], values.points[marks])
    sub = []
    for cls, b, m in batches:
        keys = b.keys[m].copy()
        keys[:, 0] = np.searchsorted(pose_rows, keys[:, 0])
        keys[:, 1] = np.searchsorted(pose_rows if cls is fx.Between2D else marks, keys[:, 1])
        sub.append(cls(keys, b.measurement[m], b.information[m]))
    fixed = np.flatnonzero(pose_rows < first)
    solution = optimize(sub, sub_values, fixed=fixed, **options)
    free = pose_rows >= first
    builder.set_values(fx.Values(solution.values.poses[free], solution.values.points), pose_rows[free], marks)
    return solution


def _compose(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The planar pose a * b [x, y, theta]."""
    c, s = np.cos(a[2]), np.sin(a[2])
    return np.array([a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], wrap(a[2] + b[2])])
