"""3-D rigid transforms as 4x4 homogeneous matrices ``T_a_b`` ``(..., 4, 4)``: the group SE(3).

``T_a_b`` maps coordinates in frame b to frame a, p_a = R_a_b p_b + t_a_b: it is the pose of b in a.
Twists (elements of se(3)) are ``xi = [rho, phi]`` ``(..., 6)``: translational part rho [m] first, rotation
vector phi [rad] second. Every function is vectorized over leading axes with numpy broadcasting.
"""

from __future__ import annotations

import numpy as np

from . import so3
from ._arrays import batch_shape, last_axis, last_two_axes

__all__ = ["compose", "exp", "from_xyz_quat", "inverse", "log", "relative", "to_xyz_quat", "transform_points"]

_SMALL = 1e-4


def from_xyz_quat(xyz, quat):
    """T ``(..., 4, 4)`` from translations ``(..., 3)`` [m] and quaternions ``[w, x, y, z]`` ``(..., 4)``."""
    xyz = last_axis(xyz, "xyz", 3)
    R = so3.quat_to_matrix(quat)
    shape = batch_shape("from_xyz_quat", xyz.shape[:-1], R.shape[:-2])
    return _assemble(np.broadcast_to(R, shape + (3, 3)), np.broadcast_to(xyz, shape + (3,)))


def to_xyz_quat(T):
    """(xyz ``(..., 3)``, quat ``(..., 4)`` with w >= 0) of transforms ``(..., 4, 4)``."""
    T = _transforms(T, "T")
    return T[..., :3, 3].copy(), so3.matrix_to_quat(T[..., :3, :3])


def compose(T_a_b, T_b_c):
    """T_a_c = T_a_b T_b_c ``(..., 4, 4)``."""
    T_a_b, T_b_c = _transforms(T_a_b, "T_a_b"), _transforms(T_b_c, "T_b_c")
    batch_shape("compose", T_a_b.shape[:-2], T_b_c.shape[:-2])
    return T_a_b @ T_b_c


def inverse(T_a_b):
    """T_b_a = [[R^T, -R^T t], [0, 1]] ``(..., 4, 4)``."""
    T = _transforms(T_a_b, "T_a_b")
    Rt = np.swapaxes(T[..., :3, :3], -1, -2)
    return _assemble(Rt, -np.einsum("...ij,...j->...i", Rt, T[..., :3, 3]))


def relative(T_w_a, T_w_b):
    """T_a_b = T_w_a^-1 T_w_b ``(..., 4, 4)``: the pose of b in a's frame."""
    T_w_a, T_w_b = _transforms(T_w_a, "T_w_a"), _transforms(T_w_b, "T_w_b")
    batch_shape("relative", T_w_a.shape[:-2], T_w_b.shape[:-2])
    return inverse(T_w_a) @ T_w_b


def transform_points(T_a_b, points_b):
    """Points ``(..., 3)`` in frame b mapped to frame a: R_a_b p + t_a_b."""
    T = _transforms(T_a_b, "T_a_b")
    p = last_axis(points_b, "points_b", 3)
    batch_shape("transform_points", T.shape[:-2], p.shape[:-1])
    return np.einsum("...ij,...j->...i", T[..., :3, :3], p) + T[..., :3, 3]


def exp(xi):
    """Transforms ``(..., 4, 4)`` of twists ``[rho, phi]`` ``(..., 6)``: R = exp(hat(phi)), t = V rho.

    V = I + B K + C K^2, K = hat(phi), B = (1 - cos t) / t^2, C = (t - sin t) / t^3, t = |phi|.
    """
    xi = last_axis(xi, "xi", 6)
    rho, phi = xi[..., :3], xi[..., 3:]
    t = np.linalg.norm(phi, axis=-1)
    small = t < _SMALL
    safe = np.where(small, 1.0, t)
    b = np.where(small, 0.5 - t**2 / 24.0 + t**4 / 720.0, (1.0 - np.cos(safe)) / safe**2)
    c = np.where(small, 1.0 / 6.0 - t**2 / 120.0 + t**4 / 5040.0, (safe - np.sin(safe)) / safe**3)
    k = so3.hat(phi)
    V = np.eye(3) + b[..., None, None] * k + c[..., None, None] * (k @ k)
    return _assemble(so3.exp(phi), np.einsum("...ij,...j->...i", V, rho))


def log(T):
    """Twists ``[rho, phi]`` ``(..., 6)`` of transforms: phi = log(R) (angle in [0, pi]), rho = V^-1 t.

    V^-1 = I - K / 2 + D K^2 with D = (1 - (t / 2) cot(t / 2)) / t^2.
    """
    T = _transforms(T, "T")
    phi = so3.log(T[..., :3, :3])
    t = np.linalg.norm(phi, axis=-1)
    small = t < _SMALL
    half = np.where(small, 1.0, 0.5 * t)
    d = np.where(
        small, 1.0 / 12.0 + t**2 / 720.0 + t**4 / 30240.0, (1.0 - half / np.tan(half)) / (4 * half**2)
    )
    k = so3.hat(phi)
    V_inv = np.eye(3) - 0.5 * k + d[..., None, None] * (k @ k)
    return np.concatenate([np.einsum("...ij,...j->...i", V_inv, T[..., :3, 3]), phi], axis=-1)


def _transforms(value, name: str) -> np.ndarray:
    return last_two_axes(value, name, 4, 4)


def _assemble(R, t):
    """[[R, t], [0, 0, 0, 1]] from rotations ``(..., 3, 3)`` and translations ``(..., 3)``."""
    T = np.zeros(R.shape[:-2] + (4, 4))
    T[..., :3, :3] = R
    T[..., :3, 3] = t
    T[..., 3, 3] = 1.0
    return T
