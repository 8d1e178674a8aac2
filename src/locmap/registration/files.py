"""Register two point-cloud files (PCD or PLY): what ``locmap register`` prints.

``voxel`` None chooses the grid: none for clouds of at most ``AUTO_POINTS`` points (object scans such as
the bunny), else ``AUTO_VOXEL`` (LiDAR scans: at 0.1 m GICP is far more accurate than at 0.25 m, for about
twice the time). The gate ``max_distance`` None is 3 voxels, or 10 times the target's median
nearest-neighbour spacing without a grid. On a grid, registration is coarse to fine: a first stage on
``COARSE`` times coarser cells (from the fine clouds) with a gate of 3 of those cells pulls a start 10 deg
and 0.5 m off into the fine stage's reach, for a few percent of the fine stage's time; the fine stage then
needs few iterations. The backend "auto" is small_gicp where it is installed and the method is not
point-to-point, else the numpy implementation.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from .._checks import as_matrix
from ..data.formats.pcd import read_pcd
from ..data.formats.ply import read_ply
from ..errors import FormatError, InputError
from .icp import icp
from .preprocess import voxel_downsample

__all__ = ["read_cloud", "read_init", "register_files"]

AUTO_POINTS = 20000
AUTO_VOXEL = 0.1  # m
COARSE = 4.0  # the first stage's cells, in fine voxels


def read_cloud(path) -> np.ndarray:
    """The finite points ``(N, 3)`` of a .pcd or .ply file; FormatError for another suffix or no point."""
    path = Path(path)
    readers = {".pcd": read_pcd, ".ply": read_ply}
    if path.suffix.lower() not in readers:
        raise FormatError(path, None, "a point cloud must be a .pcd or .ply file")
    xyz = readers[path.suffix.lower()](path).finite().xyz
    if len(xyz) == 0:
        raise FormatError(path, None, "no finite point")
    return xyz


def read_init(path) -> np.ndarray:
    """A 4x4 text matrix (4 lines of 4 numbers) from ``path``; FormatError naming the file otherwise."""
    try:
        m = np.loadtxt(path, ndmin=2)
        return as_matrix(m, "init", (4, 4))
    except (ValueError, InputError) as e:
        raise FormatError(path, None, f"--init needs a 4x4 matrix of numbers ({e})") from None


def register_files(source, target, init=None, *, method="gicp", voxel=None, max_distance=None,
                   backend="auto") -> dict:  # fmt: skip
    """T_target_source of ``source`` onto ``target`` (paths) from ``init`` (4x4 or None) as a JSON-ready dict:
    ``T_target_source``, ``covariance`` (6x6 over [x, y, z, rx, ry, rz]), ``fitness``, ``inlier_rmse_m``,
    ``iterations`` (of both stages), ``converged`` (the fine stage),
    ``voxel`` [m] (0: none), ``max_distance`` [m], ``method``, ``backend``,
    ``points`` (source, target after the grid) and ``solve_s`` (preprocessing and solve, not reading)."""
    src, tgt = read_cloud(source), read_cloud(target)
    start = time.perf_counter()
    v = (AUTO_VOXEL if max(len(src), len(tgt)) > AUTO_POINTS else 0.0) if voxel is None else float(voxel)
    if v < 0:
        raise InputError(f"--voxel must be >= 0, got {voxel}")
    if v > 0:
        src, tgt = voxel_downsample(src, v), voxel_downsample(tgt, v)
    gate = _gate(tgt, v) if max_distance is None else float(max_distance)
    chosen = _backend(backend, method)
    stages = [(COARSE * v, 3.0 * COARSE * v)] if v > 0 else []
    T, iterations = init, 0
    for cell, coarse_gate in stages:
        coarse = icp(voxel_downsample(src, cell), voxel_downsample(tgt, cell), T, method=method,
                     max_distance=max(coarse_gate, gate), backend=chosen)  # fmt: skip
        T, iterations = coarse.T, coarse.iterations
    r = icp(src, tgt, T, method=method, max_distance=gate, backend=chosen)
    solve_s = time.perf_counter() - start
    return {
        "T_target_source": r.T.tolist(),
        "covariance": r.cov.tolist(),
        "fitness": r.fitness,
        "inlier_rmse_m": r.inlier_rmse,
        "iterations": iterations + r.iterations,
        "converged": r.converged,
        "voxel": v,
        "max_distance": gate,
        "method": method,
        "backend": chosen,
        "points": [len(src), len(tgt)],
        "solve_s": solve_s,
    }


def _gate(target: np.ndarray, voxel: float) -> float:
    if voxel > 0:
        return 3.0 * voxel
    d, _ = cKDTree(target).query(target, k=2)
    return 10.0 * float(np.median(d[:, 1]))


def _backend(backend: str, method: str) -> str:
    if backend != "auto":
        return backend
    try:
        import small_gicp  # noqa: F401
    except ImportError:
        return "numpy"
    return "numpy" if method == "p2p" else "small_gicp"
