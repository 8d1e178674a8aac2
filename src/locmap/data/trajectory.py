"""A trajectory: timestamped poses, planar or 3-D."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._checks import as_matrix, as_vector
from ..errors import InputError


@dataclass(frozen=True)
class Trajectory:
    """Timestamps ``t`` (N,) [s], positions ``xyz`` (N, 3) [m] and unit quaternions ``quat`` (N, 4), scalar first.

    A planar trajectory is a 3-D one with z = 0 and yaw-only rotations; build it with ``from_planar`` and read
    it back with ``planar``. Each pose is T_world_body: it maps body coordinates into the trajectory's frame.
    """

    t: np.ndarray
    xyz: np.ndarray
    quat: np.ndarray

    def __post_init__(self):
        t = as_vector(self.t, "t")
        xyz = as_matrix(self.xyz, "xyz", (t.shape[0], 3))
        quat = as_matrix(self.quat, "quat", (t.shape[0], 4))
        norms = np.linalg.norm(quat, axis=1)
        if np.any(np.abs(norms - 1.0) > 1e-6):
            raise InputError("quat must hold unit quaternions [w, x, y, z]")
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "xyz", xyz)
        object.__setattr__(self, "quat", quat / norms[:, None])

    def __len__(self) -> int:
        return self.t.shape[0]

    @classmethod
    def from_planar(cls, t, poses) -> Trajectory:
        """From planar poses ``(N, 3)`` rows [x, y, theta]."""
        poses = as_matrix(poses, "poses", (None, 3))
        half = 0.5 * poses[:, 2]
        quat = np.column_stack([np.cos(half), np.zeros_like(half), np.zeros_like(half), np.sin(half)])
        xyz = np.column_stack([poses[:, 0], poses[:, 1], np.zeros(len(poses))])
        return cls(t, xyz, quat)

    @property
    def planar(self) -> np.ndarray:
        """Planar poses ``(N, 3)``: x, y and the yaw of each rotation."""
        w, x, y, z = self.quat.T
        yaw = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
        return np.column_stack([self.xyz[:, 0], self.xyz[:, 1], yaw])
