"""Planar poses [x, y, theta] ([m], [m], [rad]): the group SE(2) as array operations.

A pose ``a`` is the pose of a body frame in a reference frame: it maps body coordinates p to a's frame as
R(theta) p + [x, y]. Every function is vectorized over leading axes ``(..., 3)`` with numpy broadcasting;
returned headings are wrapped to [-pi, pi).
"""

from __future__ import annotations

import numpy as np

from ._arrays import batch_shape, last_axis, last_two_axes
from .angles import wrap

__all__ = [
    "compose",
    "compose_jacobians",
    "exp",
    "from_matrix",
    "inverse",
    "log",
    "relative",
    "to_matrix",
    "transform_points",
]

# Below this |theta| the exp/log coefficients use their Taylor series (the closed forms lose digits there).
_SMALL = 1e-4


def compose(a, b):
    """a o b: the pose of b's frame in a's reference frame, given b in a's body frame. ``(..., 3)``."""
    a, b = _poses(a, "a"), _poses(b, "b")
    batch_shape("compose", a.shape[:-1], b.shape[:-1])
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    x = a[..., 0] + c * b[..., 0] - s * b[..., 1]
    y = a[..., 1] + s * b[..., 0] + c * b[..., 1]
    return np.stack([x, y, wrap(a[..., 2] + b[..., 2])], axis=-1)


def inverse(a):
    """a^-1: the pose of the reference frame in a's body frame. ``(..., 3)``."""
    a = _poses(a, "a")
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    x = -c * a[..., 0] - s * a[..., 1]
    y = s * a[..., 0] - c * a[..., 1]
    return np.stack([x, y, wrap(-a[..., 2])], axis=-1)


def relative(a, b):
    """a^-1 o b: the pose of b in a's body frame (odometry between two poses, a graph edge). ``(..., 3)``."""
    a, b = _poses(a, "a"), _poses(b, "b")
    batch_shape("relative", a.shape[:-1], b.shape[:-1])
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    dx, dy = b[..., 0] - a[..., 0], b[..., 1] - a[..., 1]
    return np.stack([c * dx + s * dy, -s * dx + c * dy, wrap(b[..., 2] - a[..., 2])], axis=-1)


def transform_points(pose, points):
    """Points ``(..., 2)`` given in the pose's body frame, mapped into its reference frame: R p + t."""
    pose, points = _poses(pose, "pose"), last_axis(points, "points", 2)
    batch_shape("transform_points", pose.shape[:-1], points.shape[:-1])
    c, s = np.cos(pose[..., 2]), np.sin(pose[..., 2])
    x = pose[..., 0] + c * points[..., 0] - s * points[..., 1]
    y = pose[..., 1] + s * points[..., 0] + c * points[..., 1]
    return np.stack([x, y], axis=-1)


def exp(xi):
    """The exponential map se(2) -> SE(2) of twists ``xi = [v_x, v_y, omega]`` ``(..., 3)``.

    The pose reached by moving with constant body velocity xi for unit time: t = V(omega) v with
    V = [[sin w / w, -(1 - cos w) / w], [(1 - cos w) / w, sin w / w]], theta = wrap(omega).
    """
    xi = last_axis(xi, "xi", 3)
    w = xi[..., 2]
    a, b = _v_coefficients(w)
    x = a * xi[..., 0] - b * xi[..., 1]
    y = b * xi[..., 0] + a * xi[..., 1]
    return np.stack([x, y, wrap(w)], axis=-1)


def log(pose):
    """The logarithm SE(2) -> se(2): the twist ``[v_x, v_y, omega]`` with omega = theta in [-pi, pi).

    v = V(theta)^-1 t, with V^-1 = [[h, theta / 2], [-theta / 2, h]] and h = (theta / 2) cot(theta / 2).
    """
    pose = _poses(pose, "pose")
    w = wrap(pose[..., 2])
    half = 0.5 * w
    small = np.abs(w) < _SMALL
    safe = np.where(small, 1.0, half)
    h = np.where(small, 1.0 - w**2 / 12.0 - w**4 / 720.0, safe / np.tan(safe))
    vx = h * pose[..., 0] + half * pose[..., 1]
    vy = -half * pose[..., 0] + h * pose[..., 1]
    return np.stack([vx, vy, w], axis=-1)


def to_matrix(pose):
    """3x3 homogeneous matrices ``(..., 3, 3)`` [[R, t], [0, 0, 1]] of poses ``(..., 3)``."""
    pose = _poses(pose, "pose")
    c, s = np.cos(pose[..., 2]), np.sin(pose[..., 2])
    m = np.zeros(pose.shape[:-1] + (3, 3))
    m[..., 0, 0], m[..., 0, 1], m[..., 0, 2] = c, -s, pose[..., 0]
    m[..., 1, 0], m[..., 1, 1], m[..., 1, 2] = s, c, pose[..., 1]
    m[..., 2, 2] = 1.0
    return m


def from_matrix(matrix):
    """Poses ``(..., 3)`` from 3x3 homogeneous matrices ``(..., 3, 3)``; theta = atan2(R10, R00)."""
    m = last_two_axes(matrix, "matrix", 3, 3)
    theta = wrap(np.arctan2(m[..., 1, 0], m[..., 0, 0]))
    return np.stack([m[..., 0, 2], m[..., 1, 2], theta], axis=-1)


def compose_jacobians(a, b):
    """(J_a, J_b): d compose(a, b) / d a and / d b, each ``(..., 3, 3)``, in pose coordinates [x, y, theta].

    J_a = [[1, 0, -s x_b - c y_b], [0, 1, c x_b - s y_b], [0, 0, 1]] and
    J_b = [[c, -s, 0], [s, c, 0], [0, 0, 1]], with c, s = cos, sin of theta_a.
    Odometry propagates P_c = J_a P_a J_a^T + J_b P_b J_b^T with them.
    """
    a, b = _poses(a, "a"), _poses(b, "b")
    shape = batch_shape("compose_jacobians", a.shape[:-1], b.shape[:-1])
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    ja = np.zeros(shape + (3, 3))
    ja[..., 0, 0] = ja[..., 1, 1] = ja[..., 2, 2] = 1.0
    ja[..., 0, 2] = -s * b[..., 0] - c * b[..., 1]
    ja[..., 1, 2] = c * b[..., 0] - s * b[..., 1]
    jb = np.zeros(shape + (3, 3))
    jb[..., 0, 0], jb[..., 0, 1] = c, -s
    jb[..., 1, 0], jb[..., 1, 1] = s, c
    jb[..., 2, 2] = 1.0
    return ja, jb


def _poses(value, name: str) -> np.ndarray:
    return last_axis(value, name, 3)


def _v_coefficients(w):
    """sin(w) / w and (1 - cos w) / w, with their series near w = 0."""
    small = np.abs(w) < _SMALL
    safe = np.where(small, 1.0, w)
    a = np.where(small, 1.0 - w**2 / 6.0 + w**4 / 120.0, np.sin(safe) / safe)
    b = np.where(small, w / 2.0 - w**3 / 24.0 + w**5 / 720.0, (1.0 - np.cos(safe)) / safe)
    return a, b
