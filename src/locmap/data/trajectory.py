"""A trajectory: timestamped poses, planar or 3-D, and the association of two trajectories by time."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from .._checks import as_matrix, as_vector
from ..errors import InputError

__all__ = ["Trajectory", "associate", "rotation_defect"]


@dataclass(frozen=True)
class Trajectory:
    """Timestamps ``t`` (N,) [s], positions ``xyz`` (N, 3) [m], unit quaternions ``quat`` (N, 4) scalar first.

    A planar trajectory is a 3-D one with z = 0 and yaw-only rotations; build it with ``from_planar`` and read
    it back with ``planar``. Each pose is T_world_body: it maps body coordinates into the trajectory's frame.
    Indexing (``traj[i]``, ``traj[a:b]``, ``traj[mask]``, ``traj[index_array]``) returns a Trajectory;
    an integer gives a Trajectory of one pose.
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

    def __getitem__(self, index) -> Trajectory:
        rows = np.atleast_1d(np.arange(len(self))[index])
        return Trajectory(self.t[rows], self.xyz[rows], self.quat[rows])

    @classmethod
    def from_planar(cls, t, poses) -> Trajectory:
        """From planar poses ``(N, 3)`` rows [x, y, theta]."""
        poses = as_matrix(poses, "poses", (None, 3))
        half = 0.5 * poses[:, 2]
        quat = np.column_stack([np.cos(half), np.zeros_like(half), np.zeros_like(half), np.sin(half)])
        xyz = np.column_stack([poses[:, 0], poses[:, 1], np.zeros(len(poses))])
        return cls(t, xyz, quat)

    @classmethod
    def from_matrices(cls, t, T, tol: float = 1e-3) -> Trajectory:
        """From homogeneous poses ``T`` (N, 4, 4) or (N, 3, 4), [R | p] with R rotating body into world.

        Each R must be a rotation to within ``tol`` (max |R^T R - I|, det > 0); it is stored as the nearest
        unit quaternion, so files written with a few digits load without complaint.
        """
        T = np.asarray(T, dtype=float)
        if T.ndim != 3 or T.shape[1:] not in ((4, 4), (3, 4)):
            raise InputError(f"T must have shape (N, 4, 4) or (N, 3, 4), got {T.shape}")
        if not np.all(np.isfinite(T)):
            raise InputError("T contains NaN or infinite values")
        R = T[:, :3, :3]
        defect = rotation_defect(R)
        bad = np.flatnonzero(defect > tol)
        if bad.size:
            raise InputError(f"T[{bad[0]}] does not hold a rotation matrix (defect {defect[bad[0]]:.3g})")
        return cls(t, T[:, :3, 3], _quat_from_matrix(R))

    @property
    def planar(self) -> np.ndarray:
        """Planar poses ``(N, 3)``: x, y and the yaw of each rotation."""
        w, x, y, z = self.quat.T
        yaw = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
        return np.column_stack([self.xyz[:, 0], self.xyz[:, 1], yaw])

    @property
    def rotations(self) -> np.ndarray:
        """Rotation matrices R_world_body ``(N, 3, 3)``."""
        if len(self) == 0:
            return np.empty((0, 3, 3))
        return Rotation.from_quat(self.quat, scalar_first=True).as_matrix()

    @property
    def matrices(self) -> np.ndarray:
        """Homogeneous poses T_world_body ``(N, 4, 4)``."""
        T = np.zeros((len(self), 4, 4))
        T[:, :3, :3] = self.rotations
        T[:, :3, 3] = self.xyz
        T[:, 3, 3] = 1.0
        return T

    @property
    def distances(self) -> np.ndarray:
        """Distance travelled from the first pose to each pose ``(N,)`` [m] (sum of straight steps)."""
        steps = np.linalg.norm(np.diff(self.xyz, axis=0), axis=1)
        return np.concatenate([np.zeros(min(len(self), 1)), np.cumsum(steps)])

    @property
    def path_length(self) -> float:
        """Total distance travelled [m]."""
        return float(np.sum(np.linalg.norm(np.diff(self.xyz, axis=0), axis=1)))

    def covers(self, t) -> np.ndarray:
        """Mask of the times ``t`` inside the span [t[0], t[-1]] (where ``interpolate`` works)."""
        t = np.asarray(t, dtype=float)
        if len(self) == 0:
            return np.zeros(t.shape, dtype=bool)
        return (t >= self.t[0]) & (t <= self.t[-1])

    def interpolate(self, t) -> Trajectory:
        """Poses at times ``t`` (M,): position linear in time, rotation by slerp, between the two neighbours.

        The trajectory's times must be strictly increasing and every ``t`` inside its span (see ``covers``);
        a time outside raises InputError: it does not extrapolate.
        """
        tq = as_vector(np.atleast_1d(t), "t")
        if len(self) == 0:
            raise InputError("cannot interpolate an empty trajectory")
        if np.any(np.diff(self.t) <= 0.0):
            raise InputError("interpolate needs strictly increasing trajectory times")
        outside = ~self.covers(tq)
        if np.any(outside):
            raise InputError(
                f"{int(outside.sum())} of the times to interpolate lie outside the trajectory's span "
                f"[{self.t[0]!r}, {self.t[-1]!r}] s, the first is {tq[outside][0]!r}"
            )
        if len(self) == 1:
            return Trajectory(tq, np.repeat(self.xyz, len(tq), axis=0), np.repeat(self.quat, len(tq), axis=0))
        i = np.clip(np.searchsorted(self.t, tq, side="right") - 1, 0, len(self) - 2)
        a = (tq - self.t[i]) / (self.t[i + 1] - self.t[i])
        xyz = (1.0 - a)[:, None] * self.xyz[i] + a[:, None] * self.xyz[i + 1]
        r0 = Rotation.from_quat(self.quat[i], scalar_first=True)
        r1 = Rotation.from_quat(self.quat[i + 1], scalar_first=True)
        step = (r0.inv() * r1).as_rotvec()
        quat = (r0 * Rotation.from_rotvec(a[:, None] * step)).as_quat(scalar_first=True)
        return Trajectory(tq, xyz, quat)


def associate(ref: Trajectory, est: Trajectory, max_diff: float = 0.01, offset: float = 0.0):
    """Pair the poses of ``ref`` and ``est`` by nearest timestamp; returns ``(ref_matched, est_matched)``.

    The rule is evo's ``associate_trajectories`` (nearest-time method): starting from the trajectory with
    fewer poses (``est`` when both have as many), each of its poses takes the pose of the other whose time,
    with ``offset`` [s] added to ``est``'s times, is nearest, if it differs by at most ``max_diff`` [s];
    on a tie the earlier one. A pose of the longer trajectory may be taken twice. Both keep their own
    timestamps. The longer trajectory's times must be non-decreasing.
    """
    if not np.isfinite(max_diff) or max_diff < 0:
        raise InputError(f"max_diff must be a non-negative number of seconds, got {max_diff!r}")
    if not np.isfinite(offset):
        raise InputError(f"offset must be finite, got {offset!r}")
    if len(ref) == 0 or len(est) == 0:
        raise InputError("cannot associate an empty trajectory")
    est_longer = len(est) > len(ref)
    short, long = (ref, est) if est_longer else (est, ref)
    shift = offset if est_longer else -offset
    name = "est" if est_longer else "ref"
    if np.any(np.diff(long.t) < 0):
        raise InputError(f"{name} times must be non-decreasing to associate")
    i_short, i_long = _nearest_times(short.t, long.t + shift, max_diff)
    if i_short.size == 0:
        raise InputError(
            f"no matching timestamps between ref and est with max_diff {max_diff} s and offset {offset} s"
        )
    if est_longer:
        return short[i_short], long[i_long]
    return long[i_long], short[i_short]


def rotation_defect(R) -> np.ndarray:
    """How far each ``R`` (N, 3, 3) is from a rotation: max |R^T R - I|, or inf where det R <= 0."""
    R = np.asarray(R, dtype=float)
    if len(R) == 0:
        return np.empty(0)
    off = np.abs(np.swapaxes(R, 1, 2) @ R - np.eye(3)).max(axis=(1, 2))
    return np.where(np.linalg.det(R) > 0.0, off, np.inf)


def _nearest_times(short: np.ndarray, long: np.ndarray, max_diff: float):
    """Indices (into ``short``, into sorted ``long``) of each short time's nearest long time, if close."""
    idx = np.minimum(np.searchsorted(long, short, side="right"), len(long) - 1)
    diff_ub = long[idx] - short
    diff_lb = np.where(idx > 0, short - long[np.maximum(idx - 1, 0)], np.inf)
    upper = (diff_ub <= max_diff) & (diff_ub < diff_lb)
    lower = ~upper & (diff_lb <= max_diff) & (diff_lb <= diff_ub)
    inside = (short >= long[0] - max_diff) & (short <= long[-1] + max_diff)
    keep = inside & (upper | lower)
    return np.flatnonzero(keep), np.where(upper, idx, idx - 1)[keep]


def _quat_from_matrix(R: np.ndarray) -> np.ndarray:
    """Unit quaternions [w, x, y, z] (N, 4) of the rotations nearest to ``R`` (N, 3, 3)."""
    if len(R) == 0:
        return np.empty((0, 4))
    return Rotation.from_matrix(R).as_quat(scalar_first=True)
