"""A 3-D occupancy map in hashed voxels, OctoMap's idea (Hornung et al., Autonomous Robots 2013) without the
octree: only the voxels a ray has touched are stored, each with its clamped log odds.

A cloud inserted from a sensor origin marks the voxel of each point occupied (+``l_occ``) and the voxels its
ray crosses before it free (+``l_free``); the crossed voxels are found by sampling each ray at a quarter of a
voxel (a voxel the ray only grazes may be missed), and, as OctoMap's ``insertPointCloud`` does, every voxel is
updated once per cloud, an occupied mark winning over a free one. Voxels are keyed by their integer cell
floor(p / voxel), packed into one int64 (21 bits per axis: about +-1 million voxels from the origin), kept in
a sorted array so that updates and queries are vectorized searches.
"""

from __future__ import annotations

import numpy as np

from .._checks import as_points
from ..errors import InputError
from .occupancy import L_FREE, L_MAX, L_MIN, L_OCC

__all__ = ["VoxelOccupancy"]

_BITS = 21
_OFFSET = 1 << (_BITS - 1)


class VoxelOccupancy:
    """Hashed-voxel occupancy of cube side ``voxel`` [m] (module docstring); log-odds model and clamping as
    the planar grid's (``mapping.occupancy``)."""

    def __init__(self, voxel: float, *, l_occ=L_OCC, l_free=L_FREE, l_min=L_MIN, l_max=L_MAX):
        if not (float(voxel) > 0 and l_free < 0.0 < l_occ and l_min < 0.0 < l_max):
            raise InputError(f"need voxel > 0, l_free < 0 < l_occ, l_min < 0 < l_max; got {voxel}")
        self.voxel, self.l_occ, self.l_free, self.l_min, self.l_max = (
            float(voxel),
            l_occ,
            l_free,
            l_min,
            l_max,
        )
        self.keys = np.zeros(0, dtype=np.int64)
        self.log_odds = np.zeros(0)

    def __len__(self) -> int:
        return len(self.keys)

    def insert(self, origin, points, max_range: float = np.inf) -> int:
        """Insert a cloud ``points`` (M, 3) [m, map frame] seen from ``origin`` (3,); points farther than
        ``max_range`` only clear free space up to it. Returns the number of voxel updates."""
        o = np.asarray(origin, dtype=float).reshape(3)
        p = as_points(points, "points")
        if p.shape[1] != 3:
            raise InputError(f"points must be (M, 3), got shape {p.shape}")
        ray = p - o
        length = np.linalg.norm(ray, axis=1)
        hit = length < max_range
        reach = np.minimum(length, max_range)
        step = 0.25 * self.voxel
        count = np.ceil(reach / step).astype(np.int64)
        which = np.repeat(np.arange(len(p)), count)
        s = (np.arange(which.size) - np.repeat(np.cumsum(count) - count, count)) * step
        along = o + ray[which] * (s / np.maximum(length[which], 1e-12))[:, None]
        hits = np.unique(self.key(p[hit]))
        free = np.setdiff1d(np.unique(self.key(along)), hits, assume_unique=True)
        self._add(free, self.l_free)
        self._add(hits, self.l_occ)
        return len(free) + len(hits)

    def key(self, xyz) -> np.ndarray:
        """The packed int64 keys (M,) of the voxels holding points ``xyz`` (M, 3)."""
        c = np.floor(np.asarray(xyz, dtype=float) / self.voxel).astype(np.int64) + _OFFSET
        if c.size and (c.min() < 0 or c.max() >= 1 << _BITS):
            raise InputError(f"points beyond +-{_OFFSET * self.voxel:g} m of the origin cannot be keyed")
        return (c[:, 0] << (2 * _BITS)) | (c[:, 1] << _BITS) | c[:, 2]

    def centres(self, keys=None) -> np.ndarray:
        """The centres (K, 3) [m] of voxels ``keys`` (default: every stored voxel)."""
        k = self.keys if keys is None else np.asarray(keys, dtype=np.int64)
        mask = (1 << _BITS) - 1
        c = np.column_stack([(k >> (2 * _BITS)) & mask, (k >> _BITS) & mask, k & mask]) - _OFFSET
        return (c + 0.5) * self.voxel

    def probability(self, xyz) -> np.ndarray:
        """p(occupied) (M,) at points ``xyz`` (M, 3); 0.5 where no ray has reached."""
        at, found = self._find(self.key(as_points(xyz, "xyz")))
        l = np.zeros(len(at))
        l[found] = self.log_odds[at[found]]
        return 0.5 * (1.0 + np.tanh(0.5 * l))

    def occupied(self, threshold: float = 0.65) -> np.ndarray:
        """The centres (K, 3) [m] of the voxels with p > ``threshold`` (a point-cloud map, e.g. for PLY)."""
        return self.centres(self.keys[0.5 * (1.0 + np.tanh(0.5 * self.log_odds)) > threshold])

    def _add(self, keys, delta: float) -> None:
        """Add ``delta`` to the voxels ``keys`` (unique), inserting the new ones, clamped."""
        at, old = self._find(keys)
        idx = at[old]
        self.log_odds[idx] = np.clip(self.log_odds[idx] + delta, self.l_min, self.l_max)
        new = keys[~old]
        keys_all = np.concatenate([self.keys, new])
        values = np.concatenate([self.log_odds, np.clip(np.full(len(new), delta), self.l_min, self.l_max)])
        order = np.argsort(keys_all, kind="stable")
        self.keys, self.log_odds = keys_all[order], values[order]

    def _find(self, keys) -> tuple[np.ndarray, np.ndarray]:
        """Where ``keys`` sit in the sorted store, and whether they are there."""
        at = np.searchsorted(self.keys, keys)
        if len(self.keys) == 0:
            return at, np.zeros(len(keys), dtype=bool)
        return at, self.keys[np.minimum(at, len(self.keys) - 1)] == keys
