"""Factors of a pose(-landmark) graph, vectorized over all factors of one kind, with analytic Jacobians.

Variables live in ``Values``: planar poses ``[x, y, theta]`` (N, 3), or 3-D poses T_world_vertex (N, 4, 4),
and points (L, 2) planar or (L, 3) in 3-D [m]. A factor batch holds ``keys`` (E, k) indices into those arrays,
a measurement and the information ``Omega`` (E, r, r) of its error e; its cost is the chi-square e^T Omega e
(GTSAM reports half of it). ``linearize`` returns e (E, r) and one Jacobian (E, r, d) per key, d the dimension
of the variable's tangent: planar poses are perturbed additively (theta wrapped), 3-D poses on the right, T
exp([rho, phi]) to first order (R exp(hat(phi)), t + R rho), points additively.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from ...errors import InputError
from ...geometry import so3
from ...geometry.angles import wrap

__all__ = [
    "BearingRange2D",
    "Between2D",
    "Between3D",
    "Factor",
    "PointInPose2D",
    "PointInPose3D",
    "Position2D",
    "Prior2D",
    "Values",
    "batch",
    "chi2",
]

POSE, POINT = "pose", "point"


@dataclass(frozen=True)
class Values:
    """The variables of a graph: ``poses`` (N, 3) planar or (N, 4, 4) 3-D, ``points`` (L, 2|3) [m]."""

    poses: np.ndarray
    points: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))

    @property
    def dim(self) -> int:
        return 2 if self.poses.ndim == 2 else 3

    @property
    def pose_dof(self) -> int:
        return 3 if self.dim == 2 else 6

    def retract(self, delta_poses: np.ndarray, delta_points: np.ndarray) -> Values:
        """The values moved by tangent steps (N, 3|6) and (L, 2|3), as the module docstring defines."""
        if self.dim == 2:
            poses = self.poses + delta_poses
            poses[:, 2] = wrap(poses[:, 2])
        else:
            R, t = self.poses[:, :3, :3], self.poses[:, :3, 3]
            poses = self.poses.copy()
            poses[:, :3, :3] = R @ so3.exp(delta_poses[:, 3:])
            poses[:, :3, 3] = t + np.einsum("nij,nj->ni", R, delta_poses[:, :3])
        return Values(poses, self.points + delta_points)


@dataclass(frozen=True)
class Factor:
    """A batch of E factors of one kind: ``keys`` (E, k) into the variables of ``kinds``, a ``measurement``
    per factor and the ``information`` (E, r, r) of its error; subclasses define ``linearize(values)``."""

    keys: np.ndarray
    measurement: np.ndarray
    information: np.ndarray
    kinds: ClassVar[tuple[str, ...]] = ()


class Between2D(Factor):
    """Relative planar pose z_ij = T_i^-1 T_j (g2o EDGE_SE2): e = Log(D) of D = Z^-1 T_i^-1 T_j (GTSAM's
    Pose2 error; see ``_se2_log``), D's translation R_z^T (R_i^T (t_j - t_i) - t_z) and angle
    wrap(theta_j - theta_i - theta_z)."""

    kinds = (POSE, POSE)

    def linearize(self, values: Values):
        pi, pj = values.poses[self.keys[:, 0]], values.poses[self.keys[:, 1]]
        z = self.measurement
        ci, si = np.cos(pi[:, 2]), np.sin(pi[:, 2])
        cz, sz = np.cos(z[:, 2]), np.sin(z[:, 2])
        # the rotation R_z^T R_i^T = R(-(theta_i + theta_z)) and its derivative in theta_i
        c, s = ci * cz - si * sz, si * cz + ci * sz
        dx, dy = pj[:, 0] - pi[:, 0], pj[:, 1] - pi[:, 1]
        e = np.empty((len(z), 3))
        e[:, 0] = c * dx + s * dy - (cz * z[:, 0] + sz * z[:, 1])
        e[:, 1] = -s * dx + c * dy - (-sz * z[:, 0] + cz * z[:, 1])
        e[:, 2] = wrap(pj[:, 2] - pi[:, 2] - z[:, 2])
        Jj = np.zeros((len(z), 3, 3))
        Jj[:, 0, 0], Jj[:, 0, 1], Jj[:, 1, 0], Jj[:, 1, 1], Jj[:, 2, 2] = c, s, -s, c, 1.0
        Ji = -Jj
        Ji[:, 0, 2] = -s * dx + c * dy
        Ji[:, 1, 2] = -c * dx - s * dy
        return _se2_log(e, (Ji, Jj))


class Prior2D(Factor):
    """A planar pose prior: e = Log(Z^-1 T) (``_se2_log``) of [R_z^T (t - t_z), wrap(theta - theta_z)]."""

    kinds = (POSE,)

    def linearize(self, values: Values):
        p, z = values.poses[self.keys[:, 0]], self.measurement
        c, s = np.cos(z[:, 2]), np.sin(z[:, 2])
        dx, dy = p[:, 0] - z[:, 0], p[:, 1] - z[:, 1]
        e = np.stack([c * dx + s * dy, -s * dx + c * dy, wrap(p[:, 2] - z[:, 2])], axis=1)
        J = np.zeros((len(z), 3, 3))
        J[:, 0, 0], J[:, 0, 1], J[:, 1, 0], J[:, 1, 1], J[:, 2, 2] = c, s, -s, c, 1.0
        return _se2_log(e, (J,))


class Position2D(Factor):
    """A GPS-like position fix of a planar pose: e = [x - z_x, y - z_y] in the graph's frame [m]."""

    kinds = (POSE,)

    def linearize(self, values: Values):
        p = values.poses[self.keys[:, 0]]
        J = np.zeros((len(p), 2, 3))
        J[:, 0, 0] = J[:, 1, 1] = 1.0
        return p[:, :2] - self.measurement, (J,)


def _se2_log(d: np.ndarray, J: tuple) -> tuple:
    """Log of SE(2) elements d = [t_x, t_y, theta] (E, 3): [V^-1(theta) t, theta], V^-1 = [[a, b], [-b, a]],
    a = (theta / 2) cot(theta / 2), b = theta / 2 (GTSAM's Pose2::Logmap); with the Jacobians ``J`` of d
    carried through the chain rule."""
    th = d[:, 2]
    small = np.abs(th) < 1e-4
    h = np.where(small, 1.0, 0.5 * th)
    a = np.where(small, 1.0 - th**2 / 12.0, h / np.tan(h))
    da = np.where(small, -th / 6.0, 0.5 / np.tan(h) - 0.5 * h / np.sin(h) ** 2)
    b = 0.5 * th
    tx, ty = d[:, 0], d[:, 1]
    e = np.stack([a * tx + b * ty, -b * tx + a * ty, th], axis=1)
    M = np.zeros((len(d), 3, 3))
    M[:, 0, 0], M[:, 0, 1], M[:, 1, 0], M[:, 1, 1], M[:, 2, 2] = a, b, -b, a, 1.0
    M[:, 0, 2] = da * tx + 0.5 * ty
    M[:, 1, 2] = -0.5 * tx + da * ty
    return e, tuple(M @ Jk for Jk in J)


class BearingRange2D(Factor):
    """A bearing and range [rad, m] from planar pose i to point l (GTSAM's BearingRangeFactor2D):
    e = [wrap(atan2(dy, dx) - theta_i - bearing), |d| - range], d = l - t_i in the world frame."""

    kinds = (POSE, POINT)

    def linearize(self, values: Values):
        p, pt = values.poses[self.keys[:, 0]], values.points[self.keys[:, 1]]
        d = pt - p[:, :2]
        q = np.einsum("ni,ni->n", d, d)
        r = np.sqrt(q)
        e = np.stack(
            [
                wrap(np.arctan2(d[:, 1], d[:, 0]) - p[:, 2] - self.measurement[:, 0]),
                r - self.measurement[:, 1],
            ],
            axis=1,
        )
        Jl = np.empty((len(r), 2, 2))
        Jl[:, 0, 0], Jl[:, 0, 1] = -d[:, 1] / q, d[:, 0] / q
        Jl[:, 1, 0], Jl[:, 1, 1] = d[:, 0] / r, d[:, 1] / r
        Jp = np.zeros((len(r), 2, 3))
        Jp[:, :, :2] = -Jl
        Jp[:, 0, 2] = -1.0
        return e, (Jp, Jl)


class PointInPose2D(Factor):
    """A point l seen in planar pose i's frame [m] (g2o EDGE_SE2_XY): e = R_i^T (l - t_i) - z."""

    kinds = (POSE, POINT)

    def linearize(self, values: Values):
        p, pt = values.poses[self.keys[:, 0]], values.points[self.keys[:, 1]]
        c, s = np.cos(p[:, 2]), np.sin(p[:, 2])
        dx, dy = pt[:, 0] - p[:, 0], pt[:, 1] - p[:, 1]
        e = np.stack([c * dx + s * dy, -s * dx + c * dy], axis=1) - self.measurement
        Jl = np.empty((len(c), 2, 2))
        Jl[:, 0, 0], Jl[:, 0, 1], Jl[:, 1, 0], Jl[:, 1, 1] = c, s, -s, c
        Jp = np.zeros((len(c), 2, 3))
        Jp[:, :, :2] = -Jl
        Jp[:, 0, 2] = -s * dx + c * dy
        Jp[:, 1, 2] = -c * dx - s * dy
        return e, (Jp, Jl)


class Between3D(Factor):
    """Relative 3-D pose Z = T_i^-1 T_j (g2o EDGE_SE3:QUAT): with D = Z^-1 T_i^-1 T_j, e = [t_D, Log(R_D)]
    [m, rad], the rotation vector where g2o's own error has the quaternion's vector part (phi / 2). That is
    how GTSAM's readG2o reads the file (the information's rotation block applied to phi), so the optimum is
    GTSAM's. Right perturbations: dD = D exp(xi_j), and dD = D exp(-Ad(A^-1) xi_i), A = T_i^-1 T_j; the
    rotation error moves by Jr^-1(phi) (the inverse right Jacobian of SO(3)) times the rotation part."""

    kinds = (POSE, POSE)

    def linearize(self, values: Values):
        Ti, Tj = values.poses[self.keys[:, 0]], values.poses[self.keys[:, 1]]
        Z = self.measurement
        RiT = np.swapaxes(Ti[:, :3, :3], 1, 2)
        RA = RiT @ Tj[:, :3, :3]
        tA = np.einsum("nij,nj->ni", RiT, Tj[:, :3, 3] - Ti[:, :3, 3])
        RzT = np.swapaxes(Z[:, :3, :3], 1, 2)
        RD = RzT @ RA
        tD = np.einsum("nij,nj->ni", RzT, tA - Z[:, :3, 3])
        phi = so3.log(RD)
        E = len(Z)
        e = np.concatenate([tD, phi], axis=1)
        Jj = np.zeros((E, 6, 6))
        Jj[:, :3, :3] = RD
        Jj[:, 3:, 3:] = _right_jacobian_inverse(phi)
        # Ad(A^-1) = [[R_A^T, -R_A^T hat(t_A)], [0, R_A^T]] in [rho, phi] order
        RAT = np.swapaxes(RA, 1, 2)
        ad = np.zeros((E, 6, 6))
        ad[:, :3, :3] = RAT
        ad[:, :3, 3:] = -RAT @ so3.hat(tA)
        ad[:, 3:, 3:] = RAT
        Ji = -Jj @ ad
        return e, (Ji, Jj)


class PointInPose3D(Factor):
    """A 3-D point l seen in 3-D pose i's frame [m] (g2o EDGE_SE3_TRACKXYZ): e = R_i^T (l - t_i) - z. With
    q = R_i^T (l - t_i) and the right perturbation (R exp(hat(phi)), t + R rho), e moves by -rho + hat(q) phi
    (de/d[rho, phi] = [-I, hat(q)]) and by R_i^T dl."""

    kinds = (POSE, POINT)

    def linearize(self, values: Values):
        T, pt = values.poses[self.keys[:, 0]], values.points[self.keys[:, 1]]
        RT = np.swapaxes(T[:, :3, :3], 1, 2)
        q = np.einsum("nij,nj->ni", RT, pt - T[:, :3, 3])
        Jp = np.zeros((len(q), 3, 6))
        Jp[:, :, :3] = -np.eye(3)
        Jp[:, :, 3:] = so3.hat(q)
        return q - self.measurement, (Jp, RT)


def _right_jacobian_inverse(phi: np.ndarray) -> np.ndarray:
    """Jr^-1(phi) (E, 3, 3) = I + K / 2 + (1 / t^2 - (1 + cos t) / (2 t sin t)) K^2, K = hat(phi),
    t = |phi| (the coefficient's series 1/12 + t^2 / 720 near 0)."""
    t = np.linalg.norm(phi, axis=1)
    small = t < 1e-4
    ts = np.where(small, 1.0, t)
    c = np.where(small, 1.0 / 12.0 + t**2 / 720.0, 1.0 / ts**2 - (1.0 + np.cos(ts)) / (2.0 * ts * np.sin(ts)))
    K = so3.hat(phi)
    return np.eye(3) + 0.5 * K + c[:, None, None] * (K @ K)


def chi2(factor, values: Values) -> np.ndarray:
    """Per-factor chi-square e^T Omega e (E,)."""
    e, _ = factor.linearize(values)
    return np.einsum("ni,nij,nj->n", e, factor.information, e)


def batch(cls, keys, measurement, information):
    """A factor batch of class ``cls`` with its arrays checked: ``keys`` (E, k) ints, ``information``
    (E, r, r) symmetric, the measurement's rows matching."""
    keys = np.asarray(keys, dtype=np.int64)
    measurement = np.asarray(measurement, dtype=float)
    information = np.asarray(information, dtype=float)
    k = len(cls.kinds)
    if keys.ndim != 2 or keys.shape[1] != k:
        raise InputError(f"{cls.__name__}: keys must have shape (E, {k}), got {keys.shape}")
    E = len(keys)
    if information.ndim != 3 or information.shape[0] != E or information.shape[1] != information.shape[2]:
        raise InputError(f"{cls.__name__}: information must have shape (E, r, r) with E = {E}")
    if measurement.shape[0] != E:
        raise InputError(f"{cls.__name__}: measurement must have {E} rows, got {measurement.shape[0]}")
    if not (np.all(np.isfinite(measurement)) and np.all(np.isfinite(information))):
        raise InputError(f"{cls.__name__}: measurement and information must be finite")
    if not np.allclose(information, np.swapaxes(information, 1, 2), rtol=1e-9, atol=1e-12):
        raise InputError(f"{cls.__name__}: information matrices must be symmetric")
    return cls(keys, measurement, information)
