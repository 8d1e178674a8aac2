"""Sonar distance to a plane (a wall), the chapter's (12.78)-(12.83).

A wall is the line {p : p . [cos p_n, sin p_n] = p_r} in the world frame: ``p_r`` [m] is its normal distance
from the origin and ``p_n`` [rad] the angle of its normal (pointing from the origin to the wall) to the x
axis.
A sonar is mounted at ``[x_s, y_s, theta_s]`` in the robot's body frame [m, m, rad]. At the pose
``[x, y, theta]`` its world position is (x, y) + R(theta) (x_s, y_s), and its distance to the wall along the
normal is (12.78a)

    d = p_r - (x + x_s cos theta - y_s sin theta) cos p_n - (y + x_s sin theta + y_s cos theta) sin p_n,

valid (12.78b) while the wall lies in the beam: |wrap(theta + theta_s - p_n)| <= beam / 2 and d > 0. The
Jacobian (12.83) is dd/d[x, y, theta] = [-cos p_n, -sin p_n, x_s sin(theta - p_n) + y_s cos(theta - p_n)].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..geometry.angles import wrap
from .motion import batch_vector, wrap_heading

__all__ = ["SonarToPlane", "distance_jacobians", "distances", "visibility"]


@dataclass(frozen=True)
class SonarToPlane:
    """One sonar ``mount = (x_s, y_s, theta_s)`` [m, m, rad] and one wall ``plane = (p_r, p_n)`` [m, rad].

    ``h(x)`` is the distance (12.78a) ``(..., 1)`` [m] from poses ``(..., 3)``, ``jacobian(x)`` its Jacobian
    (12.83) ``(..., 1, 3)``, ``visible(x)`` the beam condition (12.78b) with the full ``beam`` width [rad].
    """

    mount: tuple[float, float, float]
    plane: tuple[float, float]
    beam: float = np.deg2rad(30.0)

    def __post_init__(self):
        mount = np.asarray(self.mount, dtype=float)
        plane = np.asarray(self.plane, dtype=float)
        if mount.shape != (3,) or not np.all(np.isfinite(mount)):
            raise InputError(f"mount must be three finite numbers (x_s, y_s, theta_s), got {self.mount!r}")
        if plane.shape != (2,) or not np.all(np.isfinite(plane)):
            raise InputError(f"plane must be two finite numbers (p_r, p_n), got {self.plane!r}")
        if not (np.isfinite(self.beam) and 0.0 < self.beam < 2.0 * np.pi):
            raise InputError(f"beam must be a width in (0, 2 pi) rad, got {self.beam!r}")
        object.__setattr__(self, "mount", tuple(mount.tolist()))
        object.__setattr__(self, "plane", tuple(plane.tolist()))

    def h(self, x) -> np.ndarray:
        """Distance [m] from the sonar to the wall along its normal, ``(..., 1)``, (12.78a)."""
        return distances(x, np.asarray([self.mount]), np.asarray([self.plane]))[..., 0, 0:1]

    def jacobian(self, x) -> np.ndarray:
        """dh/dx ``(..., 1, 3)``, (12.83)."""
        return distance_jacobians(x, np.asarray([self.mount]), np.asarray([self.plane]))[..., 0, 0:1, :]

    def visible(self, x) -> np.ndarray:
        """Whether the wall lies in the beam and ahead of the sonar, (12.78b); bool ``(...)``."""
        return visibility(x, np.asarray([self.mount]), np.asarray([self.plane]), self.beam)[..., 0, 0]

    def normalize(self, x) -> np.ndarray:
        """The pose with its heading wrapped (``locmap.models.motion.wrap_heading``)."""
        return wrap_heading(x)


def distances(x, mounts, planes) -> np.ndarray:
    """Distances (12.78a) ``(..., S, W)`` [m] of ``S`` sonars ``mounts (S, 3)`` to ``W`` walls
    ``planes (W, 2)`` from poses ``x (..., 3)``."""
    x = batch_vector(x, "x", 3)
    mounts, planes = _mounts(mounts), _planes(planes)
    sx, sy = _sonar_positions(x, mounts)
    cos_n, sin_n = np.cos(planes[:, 1]), np.sin(planes[:, 1])
    return planes[:, 0] - sx[..., None] * cos_n - sy[..., None] * sin_n


def distance_jacobians(x, mounts, planes) -> np.ndarray:
    """d distance / d[x, y, theta] ``(..., S, W, 3)``, (12.83)."""
    x = batch_vector(x, "x", 3)
    mounts, planes = _mounts(mounts), _planes(planes)
    a = x[..., None, None, 2] - planes[:, 1]  # theta - p_n, (..., 1, W)
    xs, ys = mounts[:, 0, None], mounts[:, 1, None]
    J = np.empty(np.broadcast_shapes(a.shape, (mounts.shape[0], planes.shape[0])) + (3,))
    J[..., 0] = -np.cos(planes[:, 1])
    J[..., 1] = -np.sin(planes[:, 1])
    J[..., 2] = xs * np.sin(a) + ys * np.cos(a)
    return J


def visibility(x, mounts, planes, beam: float) -> np.ndarray:
    """The beam condition (12.78b) ``(..., S, W)``: the wall's normal within ``beam / 2`` of the sonar's axis
    and the wall ahead of it (distance > 0)."""
    x = batch_vector(x, "x", 3)
    mounts, planes = _mounts(mounts), _planes(planes)
    axis = x[..., None, 2] + mounts[:, 2]  # (..., S)
    off = wrap(axis[..., None] - planes[:, 1])
    return (np.abs(off) <= 0.5 * beam) & (distances(x, mounts, planes) > 0.0)


def _sonar_positions(x, mounts):
    """World positions (x, y) ``(..., S)`` of the sonars."""
    c, s = np.cos(x[..., None, 2]), np.sin(x[..., None, 2])
    return (
        x[..., None, 0] + mounts[:, 0] * c - mounts[:, 1] * s,
        x[..., None, 1] + mounts[:, 0] * s + mounts[:, 1] * c,
    )


def _mounts(mounts) -> np.ndarray:
    m = np.asarray(mounts, dtype=float)
    if m.ndim != 2 or m.shape[1] != 3 or not np.all(np.isfinite(m)):
        raise InputError(f"mounts must be finite (S, 3) rows (x_s, y_s, theta_s), got shape {m.shape}")
    return m


def _planes(planes) -> np.ndarray:
    p = np.asarray(planes, dtype=float)
    if p.ndim != 2 or p.shape[1] != 2 or not np.all(np.isfinite(p)):
        raise InputError(f"planes must be finite (W, 2) rows (p_r, p_n), got shape {p.shape}")
    return p
