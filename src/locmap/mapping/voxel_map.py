"""A local point-cloud map in a voxel hash, in KISS-ICP's spirit (Vizzo et al., RA-L 2023).

Points live in cubes (squares in 2-D) of side ``voxel`` [m], hashed by their integer cell floor(p / voxel). A
cell keeps at most ``max_points`` points, the first that arrived, so the map's density stays bounded however
often a place is seen; ``remove_far`` drops the cells whose centre lies beyond ``max_distance`` [m] of the
robot, so the map stays local. ``points()`` is the reference cloud for scan-to-map registration
(``registration.icp``); write it with ``data.formats.ply.write_ply``.
"""

from __future__ import annotations

import numpy as np

from .._checks import as_points, as_vector
from ..errors import InputError
from ..registration.preprocess import voxel_keys

__all__ = ["VoxelHashMap"]


class VoxelHashMap:
    """A voxel-hash point map of dimension ``dim`` (2 or 3); see the module docstring."""

    def __init__(self, voxel: float, max_points: int = 20, max_distance: float = 100.0, dim: int = 3):
        if (
            not float(voxel) > 0.0
            or int(max_points) < 1
            or not float(max_distance) > 0.0
            or dim not in (2, 3)
        ):
            raise InputError(
                f"need voxel > 0, max_points >= 1, max_distance > 0 and dim 2 or 3; "
                f"got {voxel}, {max_points}, {max_distance}, {dim}"
            )
        self.voxel, self.max_points, self.max_distance, self.dim = (
            float(voxel),
            int(max_points),
            float(max_distance),
            dim,
        )
        self._points = np.zeros((0, dim))
        self._keys = np.zeros(0, dtype=np.int64)

    def __len__(self) -> int:
        return len(self._points)

    def points(self) -> np.ndarray:
        """A copy of the map's points ``(N, dim)`` [m], in the map frame."""
        return self._points.copy()

    def voxels(self) -> int:
        """The number of occupied cells."""
        return len(np.unique(self._keys))

    def add(self, points) -> int:
        """Insert ``points`` ``(M, dim)`` [m] (map frame) into cells with room left; returns how many went in.

        Within a cell, points already there come first, then the new ones in their given order."""
        p = as_points(points, "points", self.dim)
        if len(p) == 0:
            return 0
        keys = voxel_keys(p, self.voxel)
        order = np.argsort(keys, kind="stable")
        k_sorted = keys[order]
        first = np.searchsorted(k_sorted, k_sorted, side="left")
        rank = np.arange(len(k_sorted)) - first  # position among the new points of the same cell
        held, counts = np.unique(self._keys, return_counts=True)
        already = np.zeros(len(k_sorted), dtype=np.int64)  # points the cell holds already
        if len(held):
            pos = np.minimum(np.searchsorted(held, k_sorted), len(held) - 1)
            hit = held[pos] == k_sorted
            already[hit] = counts[pos[hit]]
        take = order[rank + already < self.max_points]
        take.sort()
        self._points = np.vstack([self._points, p[take]])
        self._keys = np.concatenate([self._keys, keys[take]])
        return len(take)

    def remove_far(self, origin) -> int:
        """Drop the cells whose centre is farther than ``max_distance`` from ``origin`` ``(dim,)``;
        returns the number of points dropped."""
        o = as_vector(origin, "origin", self.dim)
        centres = (np.floor(self._points / self.voxel) + 0.5) * self.voxel
        keep = np.linalg.norm(centres - o, axis=1) <= self.max_distance
        self._points, self._keys = self._points[keep], self._keys[keep]
        return int(np.sum(~keep))

    def update(self, scan, T_map_scan) -> int:
        """Insert a scan ``(M, dim)`` given in its sensor frame at the pose ``T_map_scan``
        ``(dim + 1, dim + 1)``, then drop the cells far from that pose; returns the points inserted."""
        T = np.asarray(T_map_scan, dtype=float)
        if T.shape != (self.dim + 1, self.dim + 1):
            raise InputError(f"T_map_scan must have shape {(self.dim + 1,) * 2}, got {T.shape}")
        p = as_points(scan, "scan", self.dim)
        added = self.add(p @ T[: self.dim, : self.dim].T + T[: self.dim, self.dim])
        self.remove_far(T[: self.dim, self.dim])
        return added
