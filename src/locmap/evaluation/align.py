"""Aligning an estimated trajectory onto a reference: none, origin (the first pose), SE(2), SE(3), Sim(3)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from .._checks import as_points
from ..data.trajectory import Trajectory
from ..errors import GeometryError, InputError

__all__ = ["Alignment", "METHODS", "align", "se2_alignment", "umeyama"]

METHODS = ("none", "origin", "se2", "se3", "sim3", "scale")


@dataclass(frozen=True)
class Alignment:
    """The similarity x -> s R x + t that maps the estimate's frame into the reference's.

    ``method`` is one of ``METHODS``; ``R`` (3, 3) a rotation, ``t`` (3,) [m], ``s`` the scale
    (1 unless sim3 or scale).
    """

    method: str
    R: np.ndarray
    t: np.ndarray
    s: float = 1.0

    @property
    def matrix(self) -> np.ndarray:
        """The homogeneous (4, 4) matrix [s R | t]."""
        M = np.eye(4)
        M[:3, :3] = self.s * self.R
        M[:3, 3] = self.t
        return M

    def apply(self, traj: Trajectory) -> Trajectory:
        """``traj`` moved by this alignment: positions s R p + t, orientations R R_i, times unchanged."""
        if len(traj) == 0:
            return traj
        rot = Rotation.from_matrix(self.R) * Rotation.from_quat(traj.quat, scalar_first=True)
        return Trajectory(traj.t, self.s * traj.xyz @ self.R.T + self.t, rot.as_quat(scalar_first=True))


def align(
    ref: Trajectory, est: Trajectory, method: str = "none", n_to_align: int | None = None
) -> tuple[Trajectory, Alignment]:
    """Align ``est`` onto ``ref``; returns (aligned est, Alignment).

    The two must already be associated: pose i of one with pose i of the other (see ``associate``).
    ``"origin"`` makes the first poses coincide: the rigid transform T_ref0 T_est0^-1 (for odometry and dead
    reckoning; with identity rotations, as position-only files have, it is the translation alone).
    ``"se3"`` and ``"sim3"`` are Umeyama's rotation + translation (+ scale) in 3-D on the positions, as evo
    does, and ``"scale"`` Umeyama's scale alone about the origin (evo's ``-s`` without ``-a``);
    ``"se2"`` is the planar closed form (``se2_alignment``): a rotation about z and an x-y translation.
    ``n_to_align`` fits se2/se3/sim3 on the first that many poses only (evo's ``--n_to_align``).
    """
    if method not in METHODS:
        raise InputError(f"align method must be one of {METHODS}, got {method!r}")
    if len(ref) != len(est):
        raise InputError(
            f"ref and est must be associated (equal lengths), got {len(ref)} and {len(est)} poses"
        )
    if n_to_align is not None and (
        isinstance(n_to_align, bool) or int(n_to_align) != n_to_align or n_to_align < 1
    ):
        raise InputError(f"n_to_align must be a positive integer, got {n_to_align!r}")
    if method == "none":
        return est, Alignment("none", np.eye(3), np.zeros(3))
    if len(est) == 0:
        raise InputError(f"align method {method!r} needs at least one matched pose")
    if method == "origin":
        R = ref.rotations[0] @ est.rotations[0].T
        alignment = Alignment("origin", R, ref.xyz[0] - R @ est.xyz[0])
        return alignment.apply(est), alignment
    n = len(est) if n_to_align is None else min(int(n_to_align), len(est))
    if method == "se2":
        R, t = se2_alignment(est.xyz[:n], ref.xyz[:n])
        s = 1.0
    elif method == "scale":
        R, t, s = np.eye(3), np.zeros(3), umeyama(est.xyz[:n], ref.xyz[:n], with_scale=True)[2]
    else:
        R, t, s = umeyama(est.xyz[:n], ref.xyz[:n], with_scale=method == "sim3")
    alignment = Alignment(method, R, t, s)
    return alignment.apply(est), alignment


def umeyama(src, dst, with_scale: bool = False) -> tuple[np.ndarray, np.ndarray, float]:
    """Rotation R (d, d), translation t (d,) and scale s minimizing sum ||dst_i - (s R src_i + t)||^2.

    Umeyama (IEEE PAMI 13(4), 1991): with the centred points' cross-covariance Sigma = U D V^T,
    R = U S V^T where S = diag(1, ..., 1, det(U V^T)), s = tr(D S) / var(src) (1 without scale) and
    t = mean(dst) - s R mean(src). ``src`` and ``dst`` are (N, d), row i of one matched to row i of the other.
    """
    src = as_points(src, "src")
    dst = as_points(dst, "dst", src.shape[1])
    if dst.shape[0] != src.shape[0]:
        raise InputError(f"src and dst must hold as many points, got {src.shape[0]} and {dst.shape[0]}")
    n, d = src.shape
    mu_src, mu_dst = src.mean(axis=0), dst.mean(axis=0)
    a, b = src - mu_src, dst - mu_dst
    U, D, Vt = np.linalg.svd(b.T @ a / n)
    if n < 2 or D[0] <= 0.0 or np.count_nonzero(D > 1e-12 * D[0]) < d - 1:
        raise GeometryError(f"the {n} points are too few or too nearly collinear for an alignment in {d}-D")
    S = np.ones(d)
    if np.linalg.det(U) * np.linalg.det(Vt) < 0.0:
        S[-1] = -1.0
    R = (U * S) @ Vt
    s = float(np.sum(D * S) / (np.sum(a * a) / n)) if with_scale else 1.0
    return R, mu_dst - s * R @ mu_src, s


def se2_alignment(src, dst) -> tuple[np.ndarray, np.ndarray]:
    """Planar alignment: R = Rz(theta) (3, 3) and t = [tx, ty, 0] minimizing the x-y residuals.

    Only x and y enter; z is left as it is. In closed form, with a = src_xy - mean and b = dst_xy - mean,
    theta = atan2(sum(a_x b_y - a_y b_x), sum(a_x b_x + a_y b_y)) and
    t_xy = mean(dst_xy) - R2(theta) mean(src_xy).
    """
    src = as_points(src, "src")
    dst = as_points(dst, "dst", src.shape[1])
    if src.shape[1] < 2 or dst.shape[0] != src.shape[0]:
        raise InputError(
            f"src and dst must be matched (N, 2) or (N, 3) points, got {src.shape} and {dst.shape}"
        )
    mu_src, mu_dst = src[:, :2].mean(axis=0), dst[:, :2].mean(axis=0)
    a, b = src[:, :2] - mu_src, dst[:, :2] - mu_dst
    sin_part = float(np.sum(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]))
    cos_part = float(np.sum(a * b))
    if np.hypot(sin_part, cos_part) <= 1e-12 * max(float(np.sum(a * a) + np.sum(b * b)), 1e-300):
        raise GeometryError("the points do not spread in x-y: the planar rotation is undetermined")
    theta = np.arctan2(sin_part, cos_part)
    c, s = np.cos(theta), np.sin(theta)
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    t = np.zeros(3)
    t[:2] = mu_dst - R[:2, :2] @ mu_src
    return R, t
