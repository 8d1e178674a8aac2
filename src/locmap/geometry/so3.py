"""3-D rotations: quaternions, rotation matrices, Euler angles, rotation vectors, and the lever arm.

Quaternions are stored scalar first, ``[w, x, y, z]`` = the lecture's ``[e0, e1, e2, e3]`` (Hamilton product;
``quat_to_matrix(q)`` rotates body vectors into the navigation frame: it is C_b^n). Euler angles are
``[roll, pitch, yaw]`` [rad] in the ZYX convention, R = Rz(yaw) Ry(pitch) Rx(roll). Rotation vectors
``phi`` [rad] are axis times angle. Every function is vectorized over leading axes; the conversion to and from
scipy's ``Rotation`` lives in ``to_scipy`` / ``from_scipy`` only.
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

# Below this angle [rad] the exp/log coefficients use their Taylor series.
_SMALL = 1e-4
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
    """Unit quaternions ``(..., 4)``, w >= 0, of rotation matrices ``(..., 3, 3)`` (Shepperd's method).

    Of the four expressions 4 w^2 = 1 + tr, 4 x^2 = 1 + 2 R00 - tr, ... the largest is used to take the square
    root, and the other components follow from sums and differences of off-diagonal pairs, so no component is
    found by dividing by a small number.
    """
    m = last_two_axes(matrix, "matrix", 3, 3)
    r00, r11, r22 = m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]
    tr = r00 + r11 + r22
    d21, d02, d10 = m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1]
    s10, s02, s21 = m[..., 1, 0] + m[..., 0, 1], m[..., 0, 2] + m[..., 2, 0], m[..., 2, 1] + m[..., 1, 2]
    # Each candidate is 4 q_k times q (unnormalized); row k is best conditioned when q_k is the largest.
    candidates = np.stack(
        [
            np.stack([1 + tr, d21, d02, d10], -1),
            np.stack([d21, 1 + 2 * r00 - tr, s10, s02], -1),
            np.stack([d02, s10, 1 + 2 * r11 - tr, s21], -1),
            np.stack([d10, s02, s21, 1 + 2 * r22 - tr], -1),
        ],
        axis=-2,
    )
    best = np.argmax(np.stack([tr, r00, r11, r22], -1), axis=-1)
    q = np.take_along_axis(candidates, best[..., None, None], axis=-2)[..., 0, :]
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., :1] < 0, -q, q)


def quat_multiply(p, q):
    """Hamilton products p (x) q ``(..., 4)``, so that quat_to_matrix(p (x) q) = C(p) C(q)."""
    p, q = last_axis(p, "p", 4), last_axis(q, "q", 4)
    batch_shape("quat_multiply", p.shape[:-1], q.shape[:-1])
    pw, px, py, pz = np.moveaxis(p, -1, 0)
    qw, qx, qy, qz = np.moveaxis(q, -1, 0)
    return np.stack(
        [
            pw * qw - px * qx - py * qy - pz * qz,
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw,
        ],
        axis=-1,
    )


def quat_conjugate(quat):
    """Conjugates [w, -x, -y, -z] ``(..., 4)``; for unit quaternions, the inverse rotation."""
    q = last_axis(quat, "quat", 4)
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def quat_normalize(quat):
    """Quaternions scaled to unit norm ``(..., 4)``; InputError for a zero or non-finite quaternion."""
    q = last_axis(quat, "quat", 4)
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    if not np.all(np.isfinite(n)) or np.any(n == 0.0):
        raise InputError("quat must hold finite, non-zero quaternions [w, x, y, z]")
    return q / n


def euler_to_matrix(rpy):
    """Rotation matrices Rz(yaw) Ry(pitch) Rx(roll) ``(..., 3, 3)`` of Euler angles ``[roll, pitch, yaw]``."""
    rpy = last_axis(rpy, "rpy", 3)
    cr, cp, cy = np.moveaxis(np.cos(rpy), -1, 0)
    sr, sp, sy = np.moveaxis(np.sin(rpy), -1, 0)
    return np.stack(
        [
            np.stack([cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr], -1),
            np.stack([sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr], -1),
            np.stack([-sp, cp * sr, cp * cr], -1),
        ],
        axis=-2,
    )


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
    rpy = last_axis(rpy, "rpy", 3)
    cr, cp, cy = np.moveaxis(np.cos(0.5 * rpy), -1, 0)
    sr, sp, sy = np.moveaxis(np.sin(0.5 * rpy), -1, 0)
    q = np.stack(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ],
        axis=-1,
    )
    return np.where(q[..., :1] < 0, -q, q)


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
    """Rotation matrices ``(..., 3, 3)`` of rotation vectors ``phi`` (Rodrigues): I + A K + B K^2.

    K = hat(phi), A = sin(t) / t, B = (1 - cos t) / t^2, t = |phi|, with their series near t = 0.
    """
    phi = last_axis(phi, "phi", 3)
    t = np.linalg.norm(phi, axis=-1)
    a, b = _rodrigues_ab(t)
    k = hat(phi)
    return np.eye(3) + a[..., None, None] * k + b[..., None, None] * (k @ k)


def log(matrix):
    """Rotation vectors ``(..., 3)``, angle in [0, pi], of rotation matrices ``(..., 3, 3)``.

    The angle is atan2(|s|, (tr R - 1) / 2) with s = vee(R - R^T) / 2 = sin(t) n; away from pi the axis is
    s / |s|; near pi (where s vanishes) it is the dominant column of
    (R + R^T) / 2 - cos(t) I = (1 - cos t) n n^T, signed to agree with s.
    """
    m = last_two_axes(matrix, "matrix", 3, 3)
    s = 0.5 * vee(m - np.swapaxes(m, -1, -2))
    c = 0.5 * (np.trace(m, axis1=-2, axis2=-1) - 1.0)
    sn = np.linalg.norm(s, axis=-1)
    t = np.arctan2(sn, c)
    small = t < _SMALL
    scale = np.where(small, 1.0 + t**2 / 6.0 + 7.0 * t**4 / 360.0, t / np.where(small, 1.0, sn))
    phi = scale[..., None] * s
    near_pi = c < -0.9
    if np.any(near_pi):
        sym = 0.5 * (m + np.swapaxes(m, -1, -2)) - c[..., None, None] * np.eye(3)
        k = np.argmax(np.diagonal(sym, axis1=-2, axis2=-1), axis=-1)
        n = np.take_along_axis(sym, k[..., None, None], axis=-1)[..., 0]
        n = n / np.linalg.norm(n, axis=-1, keepdims=True)
        n = np.where(np.sum(n * s, axis=-1, keepdims=True) < 0, -n, n)
        phi = np.where(near_pi[..., None], t[..., None] * n, phi)
    return phi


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


def _rodrigues_ab(t):
    """sin(t) / t and (1 - cos t) / t^2, with their series near t = 0."""
    small = t < _SMALL
    safe = np.where(small, 1.0, t)
    a = np.where(small, 1.0 - t**2 / 6.0 + t**4 / 120.0, np.sin(safe) / safe)
    b = np.where(small, 0.5 - t**2 / 24.0 + t**4 / 720.0, (1.0 - np.cos(safe)) / safe**2)
    return a, b
