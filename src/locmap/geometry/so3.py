"""3-D rotations: quaternions, rotation matrices, Euler angles, rotation vectors, and the lever arm.

Quaternions are stored scalar first, ``[w, x, y, z]`` = the lecture's ``[e0, e1, e2, e3]`` (Hamilton product;
``quat_to_matrix(q)`` rotates body vectors into the navigation frame: it is C_b^n). Euler angles are
``[roll, pitch, yaw]`` [rad] in the ZYX convention, R = Rz(yaw) Ry(pitch) Rx(roll). Rotation vectors
``phi`` [rad] are axis times angle. Every function is vectorized over leading axes.

The conversions go through scipy's ``Rotation`` (``to_scipy`` / ``from_scipy`` pass ``scalar_first=True``).
Written out here is only what scipy lacks or what a test compares with it: the lecture's C_b^n from e0..e3
and its E_b^n and lever arm, ``hat`` / ``vee``, and ``matrix_to_euler``, which stays exact at gimbal lock
(scipy's ``as_euler`` zeroes the third angle within about 1e-7 rad of it and then misses the matrix by up to
1e-9).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from ..errors import InputError
from ._arrays import batch_shape, last_axis, last_two_axes, scalars
from .angles import wrap

__all__ = [
    "PITCH_SINGULARITY_TOL",
    "euler_rate_matrix",
    "euler_to_matrix",
    "euler_to_quat",
    "exp",
    "from_scipy",
    "hat",
    "lever_arm",
    "log",
    "matrix_to_euler",
    "matrix_to_quat",
    "quat_conjugate",
    "quat_multiply",
    "quat_normalize",
    "quat_to_euler",
    "quat_to_matrix",
    "to_scipy",
    "vee",
]

# |cos(pitch)| below this is treated as the Euler-angle singularity (gimbal lock).
PITCH_SINGULARITY_TOL = 1e-9


def quat_to_matrix(quat):
    """Rotation matrices C_b^n ``(..., 3, 3)`` of quaternions ``[e0, e1, e2, e3]`` ``(..., 4)`` (lecture).

    C_b^n = [[e0^2 + e1^2 - e2^2 - e3^2, 2(e1 e2 - e0 e3), 2(e1 e3 + e0 e2)],
             [2(e1 e2 + e0 e3), e0^2 - e1^2 + e2^2 - e3^2, 2(e2 e3 - e0 e1)],
             [2(e1 e3 - e0 e2), 2(e2 e3 + e0 e1), e0^2 - e1^2 - e2^2 + e3^2]],
    evaluated on the normalized quaternion (the formula assumes a unit one).
    """
    e0, e1, e2, e3 = np.moveaxis(quat_normalize(quat), -1, 0)
    return np.stack(
        [
            np.stack([e0**2 + e1**2 - e2**2 - e3**2, 2 * (e1 * e2 - e0 * e3), 2 * (e1 * e3 + e0 * e2)], -1),
            np.stack([2 * (e1 * e2 + e0 * e3), e0**2 - e1**2 + e2**2 - e3**2, 2 * (e2 * e3 - e0 * e1)], -1),
            np.stack([2 * (e1 * e3 - e0 * e2), 2 * (e2 * e3 + e0 * e1), e0**2 - e1**2 - e2**2 + e3**2], -1),
        ],
        axis=-2,
    )


def matrix_to_quat(matrix):
    """Unit quaternions ``(..., 4)``, w >= 0, of the rotations nearest to matrices ``(..., 3, 3)`` (scipy)."""
    m = last_two_axes(matrix, "matrix", 3, 3)
    if np.any(np.linalg.det(m) <= 0.0):
        raise InputError("matrix must hold rotation matrices (determinant +1)")
    return from_scipy(Rotation.from_matrix(m))


def quat_multiply(p, q):
    """Hamilton products p (x) q ``(..., 4)`` of the unit quaternions, w >= 0: the rotation C(p) C(q)."""
    p, q = last_axis(p, "p", 4), last_axis(q, "q", 4)
    batch_shape("quat_multiply", p.shape[:-1], q.shape[:-1])
    return from_scipy(to_scipy(p) * to_scipy(q))


def quat_conjugate(quat):
    """The inverse rotations ``(..., 4)``, w >= 0: the conjugates [w, -x, -y, -z] of the unit quaternions."""
    return from_scipy(to_scipy(quat).inv())


def quat_normalize(quat):
    """Quaternions scaled to unit norm ``(..., 4)``; InputError for a zero or non-finite quaternion."""
    q = last_axis(quat, "quat", 4)
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    if not np.all(np.isfinite(n)) or np.any(n == 0.0):
        raise InputError("quat must hold finite, non-zero quaternions [w, x, y, z]")
    return q / n


def euler_to_matrix(rpy):
    """Rotation matrices Rz(yaw) Ry(pitch) Rx(roll) ``(..., 3, 3)`` of Euler angles ``[roll, pitch, yaw]``."""
    return _from_euler(rpy).as_matrix()


def matrix_to_euler(matrix):
    """Euler angles ``[roll, pitch, yaw]`` ``(..., 3)`` of rotation matrices.

    Pitch lies in [-pi/2, pi/2], roll and yaw in [-pi, pi).

    yaw = atan2(R10, R00); with it, Rz(yaw)^T R = Ry(pitch) Rx(roll) gives pitch and roll without dividing by
    cos(pitch). At gimbal lock (pitch = +-pi/2) only roll -+ yaw is defined; yaw then comes out 0 (or whatever
    the rounding in R00, R10 says) and roll absorbs the rest, so the matrix is always reproduced.
    """
    m = last_two_axes(matrix, "matrix", 3, 3)
    yaw = np.arctan2(m[..., 1, 0], m[..., 0, 0])
    cy, sy = np.cos(yaw), np.sin(yaw)
    pitch = np.arctan2(-m[..., 2, 0], cy * m[..., 0, 0] + sy * m[..., 1, 0])
    roll = np.arctan2(sy * m[..., 0, 2] - cy * m[..., 1, 2], cy * m[..., 1, 1] - sy * m[..., 0, 1])
    return np.stack([wrap(roll), pitch, wrap(yaw)], axis=-1)


def euler_to_quat(rpy):
    """Unit quaternions ``(..., 4)``, w >= 0, of Euler angles ``[roll, pitch, yaw]``: q_z q_y q_x."""
    return from_scipy(_from_euler(rpy))


def quat_to_euler(quat):
    """Euler angles ``[roll, pitch, yaw]`` ``(..., 3)`` of quaternions ``[w, x, y, z]``."""
    return matrix_to_euler(quat_to_matrix(quat))


def euler_rate_matrix(roll, pitch):
    """E_b^n ``(..., 3, 3)``: Euler-angle rates [roll, pitch, yaw]' = E_b^n omega_nb^b of body rates [rad/s].

    E = [[1, sin r tan p, cos r tan p], [0, cos r, -sin r], [0, sin r / cos p, cos r / cos p]] (the lecture's
    attitude update Psi_k = Psi_{k-1} + E_b^n omega dt). It does not exist at pitch = +-pi/2: InputError
    there.
    """
    roll, pitch = scalars(roll, "roll"), scalars(pitch, "pitch")
    batch_shape("euler_rate_matrix", roll.shape, pitch.shape)
    cp = np.cos(pitch)
    if np.any(np.abs(cp) < PITCH_SINGULARITY_TOL):
        raise InputError(
            "euler_rate_matrix: pitch is at +-pi/2, where Euler-angle rates are undefined (gimbal lock); "
            "use quaternions or rotation matrices there"
        )
    cr, sr, tp = np.cos(roll), np.sin(roll), np.tan(pitch)
    zero, one = np.zeros_like(cr * cp), np.ones_like(cr * cp)
    return np.stack(
        [
            np.stack([one, sr * tp, cr * tp], -1),
            np.stack([zero, cr * one, -sr * one], -1),
            np.stack([zero, sr / cp, cr / cp], -1),
        ],
        axis=-2,
    )


def hat(v):
    """Skew-symmetric matrices ``(..., 3, 3)`` with hat(v) u = v x u, of vectors ``(..., 3)``."""
    v = last_axis(v, "v", 3)
    x, y, z = np.moveaxis(v, -1, 0)
    zero = np.zeros_like(x)
    return np.stack(
        [np.stack([zero, -z, y], -1), np.stack([z, zero, -x], -1), np.stack([-y, x, zero], -1)], axis=-2
    )


def vee(matrix):
    """The vectors ``(..., 3)`` of skew-symmetric matrices (inverse of ``hat``; reads the lower triangle)."""
    m = last_two_axes(matrix, "matrix", 3, 3)
    return np.stack([m[..., 2, 1], m[..., 0, 2], m[..., 1, 0]], axis=-1)


def exp(phi):
    """Rotation matrices ``(..., 3, 3)`` of rotation vectors ``phi`` (Rodrigues: I + sin t K + (1 - cos t) K^2
    with K = hat(phi / t), t = |phi|), by scipy's ``Rotation.from_rotvec``."""
    return Rotation.from_rotvec(last_axis(phi, "phi", 3)).as_matrix()


def log(matrix):
    """Rotation vectors ``(..., 3)``, angle in [0, pi], of rotation matrices ``(..., 3, 3)`` (scipy).

    The matrices must be rotations (orthonormal, determinant +1, as products of rotations are to rounding):
    they are not projected onto the nearest one first.
    """
    m = last_two_axes(matrix, "matrix", 3, 3)
    return Rotation.from_matrix(m, assume_valid=True).as_rotvec()


def lever_arm(p_nav, R_nav_body, p_lever_body):
    """Position ``(..., 3)`` of a point at lever arm p_lr^b: p_l^n = p^n + C_b^n p_lr^b (lecture)."""
    p = last_axis(p_nav, "p_nav", 3)
    R = last_two_axes(R_nav_body, "R_nav_body", 3, 3)
    lever = last_axis(p_lever_body, "p_lever_body", 3)
    batch_shape("lever_arm", p.shape[:-1], R.shape[:-2], lever.shape[:-1])
    return p + np.einsum("...ij,...j->...i", R, lever)


def to_scipy(quat) -> Rotation:
    """scipy ``Rotation`` of quaternions ``[w, x, y, z]`` ``(..., 4)`` (passed with ``scalar_first=True``)."""
    return Rotation.from_quat(quat_normalize(quat), scalar_first=True)


def from_scipy(rotation: Rotation) -> np.ndarray:
    """Quaternions ``[w, x, y, z]`` ``(..., 4)``, w >= 0, of a scipy ``Rotation``."""
    if not isinstance(rotation, Rotation):
        raise InputError(f"rotation must be a scipy Rotation, got {type(rotation).__name__}")
    return rotation.as_quat(canonical=True, scalar_first=True)


def _from_euler(rpy) -> Rotation:
    rpy = last_axis(rpy, "rpy", 3)
    return Rotation.from_euler("ZYX", rpy[..., ::-1])
