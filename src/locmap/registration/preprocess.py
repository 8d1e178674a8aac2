"""Point-cloud preprocessing for registration, vectorized: voxel-grid downsampling, range cropping, the points
of a planar laser scan, and local normals and covariances from each point's nearest neighbours."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from .._checks import as_points, as_vector
from ..errors import InputError

__all__ = [
    "crop_range",
    "estimate_normals",
    "local_covariances",
    "plane_covariances",
    "scan_points",
    "voxel_downsample",
    "voxel_keys",
]


def voxel_downsample(points, voxel: float) -> np.ndarray:
    """The centroid of the points in each occupied cube (square in 2-D) of side ``voxel`` [m].

    Cells are floor(p / voxel), as in PCL's VoxelGrid; the output ``(M, d)`` is ordered by cell.
    """
    p = as_points(points, "points")
    voxel = _positive(voxel, "voxel")
    if len(p) == 0:
        return p.copy()
    _, inverse, counts = np.unique(voxel_keys(p, voxel), return_inverse=True, return_counts=True)
    sums = np.stack(
        [np.bincount(inverse, weights=p[:, j], minlength=len(counts)) for j in range(p.shape[1])], 1
    )
    return sums / counts[:, None]


def voxel_keys(points: np.ndarray, voxel: float) -> np.ndarray:
    """One int64 key per point for its cell floor(p / voxel): 21 bits per axis in 3-D, 31 in 2-D, so cells
    within +-2^20 (3-D) or +-2^30 (2-D) of the origin; InputError for points beyond."""
    cells = np.floor(points / voxel).astype(np.int64)
    bits = 21 if points.shape[1] == 3 else 31
    half = 1 << (bits - 1)
    if cells.size and (cells.min() < -half or cells.max() >= half):
        raise InputError(f"points lie more than {half} cells of {voxel} m from the origin: voxel too small")
    key = np.zeros(len(points), dtype=np.int64)
    for j in range(points.shape[1]):
        key = (key << bits) | (cells[:, j] + half)
    return key


def crop_range(points, min_range: float = 0.0, max_range: float = np.inf, origin=None) -> np.ndarray:
    """The points whose distance from ``origin`` (default 0, the sensor) is in [min_range, max_range] [m]."""
    p = as_points(points, "points")
    o = np.zeros(p.shape[1]) if origin is None else as_vector(origin, "origin", p.shape[1])
    if not 0.0 <= min_range <= max_range:
        raise InputError(f"need 0 <= min_range <= max_range, got {min_range}, {max_range}")
    r = np.linalg.norm(p - o, axis=1)
    return p[(r >= min_range) & (r <= max_range)]


def scan_points(
    ranges, angle_min: float, angle_increment: float, *, max_range: float = np.inf, min_range=0.0
):
    """Points ``(M, 2)`` [m] in the laser frame of the beams of a planar scan with a return.

    Beam i points at angle_min + i angle_increment [rad]; returns outside [min_range, max_range) (a laser's
    "no return" reads its maximum range) are dropped.
    """
    r = as_vector(ranges, "ranges")
    a = angle_min + angle_increment * np.arange(len(r))
    keep = (r >= min_range) & (r < max_range)
    return np.column_stack([r[keep] * np.cos(a[keep]), r[keep] * np.sin(a[keep])])


def local_covariances(points, k: int = 10, tree: cKDTree | None = None) -> np.ndarray:
    """The sample covariance ``(N, d, d)`` [m^2] of each point's ``k`` nearest neighbours (itself one)."""
    p = as_points(points, "points")
    k = int(k)
    if not 3 <= k <= len(p):
        raise InputError(f"k must be in [3, {len(p)}] (number of points), got {k}")
    tree = cKDTree(p) if tree is None else tree
    _, idx = tree.query(p, k=k)
    nb = p[idx]
    centred = nb - nb.mean(axis=1, keepdims=True)
    return np.swapaxes(centred, 1, 2) @ centred / k


def estimate_normals(points, k: int = 10, tree: cKDTree | None = None) -> np.ndarray:
    """Unit normals ``(N, d)``: the eigenvector of the smallest eigenvalue of each point's neighbourhood
    covariance (``local_covariances``), its sign turned toward the origin (the sensor)."""
    p = as_points(points, "points")
    _, vecs = np.linalg.eigh(local_covariances(p, k, tree))
    n = vecs[:, :, 0]
    flip = np.einsum("ni,ni->n", n, p) > 0.0
    n[flip] *= -1.0
    return n


def plane_covariances(points, k: int = 10, epsilon: float = 1e-3, tree: cKDTree | None = None) -> np.ndarray:
    """Generalized-ICP covariances ``(N, d, d)``: each neighbourhood's eigenvectors with the eigenvalues
    replaced by (epsilon, 1, 1) (3-D) or (epsilon, 1) (2-D), smallest first: a surface (line) element that is
    certain along its normal (Segal, Haehnel and Thrun, RSS 2009, sec. III-B). Dimensionless."""
    p = as_points(points, "points")
    _, vecs = np.linalg.eigh(local_covariances(p, k, tree))
    scale = np.ones(p.shape[1])
    scale[0] = _positive(epsilon, "epsilon")
    return np.einsum("nij,j,nkj->nik", vecs, scale, vecs)


def _positive(value, name: str) -> float:
    v = float(value)
    if not v > 0.0 or not np.isfinite(v):
        raise InputError(f"{name} must be a positive number, got {value!r}")
    return v
