"""A planar pose graph for laser SLAM: one pose per scan, scan-matching odometry edges and loop closure
edges (``slam.graph.Between2D``), optimized by ``slam.graph.optimize`` with a robust kernel, and seeded
false loops to test it.

Edge information. A registration gives z = [x, y, theta] (the later scan's pose in the earlier one's frame)
and a covariance C over z's coordinates (``laser_odometry``'s convention; ``icp_to_pose_covariance`` takes
ICP's left perturbation there). ``Between2D``'s error is Log(Z^-1 T_i^-1 T_j), whose translation part is
R_z^T times z's translation error to first order, so its covariance is A C A^T with A = diag(R_z^T, 1); a
floor ``floor`` (3,) of standard deviations [m, m, rad] is added in quadrature, since ICP's sigma^2 H^-1
counts each beam as independent and is overconfident.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from ..geometry import se2
from .graph import factors as fx
from .graph.kernels import Kernel
from .graph.solver import Solution, optimize

__all__ = ["LaserGraph", "edge_information", "false_loops", "icp_to_pose_covariance"]


class LaserGraph:
    """Poses (N, 3) [m, rad] in the map frame (pose 0 at ``pose0``, held fixed), odometry edges k-1 -> k
    and loop edges j -> i, each with its information over ``Between2D``'s error."""

    def __init__(self, pose0=(0.0, 0.0, 0.0), floor=(0.01, 0.01, 0.005)):
        self.poses = [np.asarray(pose0, dtype=float)]
        self.floor = np.asarray(floor, dtype=float)
        if self.floor.shape != (3,) or np.any(self.floor < 0):
            raise InputError(f"floor must be 3 non-negative standard deviations, got {floor!r}")
        self._edges = {"odometry": ([], [], []), "loop": ([], [], [])}

    def add_odometry(self, z, cov) -> int:
        """A new pose at the last pose composed with ``z`` [x, y, theta] of covariance ``cov`` (3, 3) over
        z's coordinates; returns its index."""
        n = len(self.poses)
        self._add("odometry", n - 1, n, z, cov)
        self.poses.append(se2.compose(self.poses[-1], np.asarray(z, dtype=float)))
        return n

    def add_loop(self, j: int, i: int, z, cov) -> None:
        """A loop edge: pose ``i`` measured at ``z`` in pose ``j``'s frame, covariance ``cov`` over z."""
        n = len(self.poses)
        if not (0 <= j < n and 0 <= i < n and i != j):
            raise InputError(f"loop poses must be two of [0, {n}), got {j}, {i}")
        self._add("loop", j, i, z, cov)

    def _add(self, kind, a, b, z, cov) -> None:
        keys, zs, infos = self._edges[kind]
        keys.append((a, b))
        zs.append(np.asarray(z, dtype=float))
        infos.append(edge_information(z, cov, self.floor))

    @property
    def loops(self) -> np.ndarray:
        """The loop edges' pose pairs (K, 2) as (earlier j, later i)."""
        return np.array(self._edges["loop"][0], dtype=np.int64).reshape(-1, 2)

    def factors(self) -> list:
        """The odometry and loop edges as ``Between2D`` batches (a batch only where it has edges)."""
        out = []
        for keys, zs, infos in self._edges.values():
            if keys:
                out.append(fx.Between2D(np.array(keys, dtype=np.int64), np.array(zs), np.array(infos)))
        return out

    def solve(self, kernel: Kernel | None = None, max_iterations: int = 100) -> Solution:
        """Optimize every pose (pose 0 fixed) from the current ones by Levenberg-Marquardt with ``kernel``
        on all edges, and store the result."""
        solution = optimize(
            self.factors(),
            fx.Values(np.array(self.poses)),
            fixed=(0,),
            method="lm",
            kernel=kernel,
            max_iterations=max_iterations,
        )
        self.poses = list(solution.values.poses)
        return solution


def edge_information(z, cov, floor=(0.0, 0.0, 0.0)) -> np.ndarray:
    """The information (3, 3) of ``Between2D``'s error for a measurement ``z`` whose covariance over
    [x, y, theta] is ``cov``: (A C A^T + diag(floor^2))^-1, A = diag(R_z^T, 1) (module docstring)."""
    z, cov = np.asarray(z, dtype=float), np.asarray(cov, dtype=float)
    if z.shape != (3,) or cov.shape != (3, 3) or not np.all(np.isfinite(cov)):
        raise InputError(f"z must be (3,) and cov a finite (3, 3), got {z.shape} and {cov.shape}")
    c, s = np.cos(z[2]), np.sin(z[2])
    A = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
    C = A @ cov @ A.T + np.diag(np.square(np.asarray(floor, dtype=float)))
    return np.linalg.inv(0.5 * (C + C.T))


def icp_to_pose_covariance(z, cov_left) -> np.ndarray:
    """ICP's covariance of T_target_source = Exp(delta) T (left perturbation delta in the target frame)
    taken to the coordinates [x, y, theta] of z = T: J C J^T, J = [[1, 0, -z_y], [0, 1, z_x], [0, 0, 1]]."""
    J = np.array([[1.0, 0.0, -z[1]], [0.0, 1.0, z[0]], [0.0, 0.0, 1.0]])
    return J @ np.asarray(cov_left, dtype=float) @ J.T


def false_loops(loops, positions, rng: np.random.Generator, fraction: float = 0.05, min_distance=10.0):
    """Seeded false loop pairs (K', 2) and the index (K',) of the true loop whose measurement each carries:
    K' = round(``fraction`` K) pairs of poses more than ``min_distance`` [m] apart in ``positions`` (N, 2),
    each with a randomly chosen true loop of ``loops`` (K, 2) (the issue's injection test)."""
    loops = np.asarray(loops, dtype=np.int64).reshape(-1, 2)
    positions = np.asarray(positions, dtype=float)
    count = int(round(fraction * len(loops)))
    if count == 0:
        return np.zeros((0, 2), dtype=np.int64), np.zeros(0, dtype=np.int64)
    pairs = []
    for _ in range(1000 * count):
        a, b = np.sort(rng.choice(len(positions), size=2, replace=False))
        if np.hypot(*(positions[a] - positions[b])) > min_distance:
            pairs.append((a, b))
            if len(pairs) == count:
                break
    if len(pairs) < count:
        raise InputError(f"fewer than {count} pose pairs lie more than {min_distance} m apart")
    return np.array(pairs, dtype=np.int64), rng.integers(0, len(loops), size=count)
