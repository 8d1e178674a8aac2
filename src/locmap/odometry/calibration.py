"""Calibration of odometry by a Kalman filter whose state is the odometry's parameters (the chapter's
"Kalman filter for sensor calibration"), observed through an external pose reference.

Commanded velocities (v, omega) are what a robot believes it does; what it does is v' = s_v v and
omega' = s_omega omega + b_omega. The state p = [s_v, s_omega, b_omega] is constant (a random walk of
covariance ``Q`` per window at most). Each measurement is a reference segment: the relative pose
z = (pose at t_a)^-1 (pose at t_b) [m, m, rad] of the reference (ground truth, or landmark fixes) over a
window [t_a, t_b], predicted by h(p), the held commands integrated over the window with the parameters p
(exact arcs). The EKF update linearizes h by central differences; R is the covariance of z, which holds
the odometry's own random error over a window as well as the reference's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._checks import as_matrix, as_vector
from ..errors import InputError
from ..estimation import ekf
from ..estimation.gaussian import Gaussian
from ..geometry import se2
from ..geometry.angles import wrap

__all__ = ["VelocityCalibration", "apply_velocity_calibration", "calibrate_velocity", "integrate_held"]


@dataclass(frozen=True)
class VelocityCalibration:
    """Parameters [s_v, s_omega, b_omega] (3,) [-, -, rad/s], their covariance (3, 3), NIS per window."""

    mean: np.ndarray
    cov: np.ndarray
    nis: np.ndarray
    windows: int
    rejected: int

    def apply(self, v, omega) -> tuple[np.ndarray, np.ndarray]:
        """Calibrated velocities (s_v v, s_omega omega + b_omega) from commands v [m/s], omega [rad/s]."""
        return apply_velocity_calibration(self.mean, v, omega)


def apply_velocity_calibration(params, v, omega) -> tuple[np.ndarray, np.ndarray]:
    """(s_v v, s_omega omega + b_omega) for ``params`` = [s_v, s_omega, b_omega]."""
    s_v, s_w, b_w = as_vector(params, "params", 3)
    return s_v * np.asarray(v, dtype=float), s_w * np.asarray(omega, dtype=float) + b_w


def calibrate_velocity(
    t_cmd,
    commands,
    t_ref,
    ref_poses,
    window: float = 2.0,
    R=None,
    prior: Gaussian | None = None,
    Q=None,
    gate: float | None = 0.999,
) -> VelocityCalibration:
    """EKF estimate of [s_v, s_omega, b_omega] from held commands and reference poses.

    ``t_cmd`` (N,) [s] and ``commands`` (N, 2) [v, omega]: command i holds over [t_cmd[i], t_cmd[i + 1]).
    ``t_ref`` (M,) and ``ref_poses`` (M, 3) the reference; windows of ``window`` [s] between reference epochs
    follow one another. ``R`` (3, 3) the covariance of a window's relative pose (default
    diag(0.05 m, 0.05 m, 0.03 rad)^2), ``prior`` defaults to N([1, 1, 0], diag(0.3, 0.3, 0.1)^2), ``Q`` is
    added to the parameters' covariance before each window. Windows whose NIS exceeds ``gate`` (a chi-square
    probability; None: no gate) are rejected, e.g. where the robot was pushed or the reference jumped.
    """
    t_cmd = as_vector(t_cmd, "t_cmd")
    cmd = as_matrix(commands, "commands", (t_cmd.shape[0], 2))
    t_ref = as_vector(t_ref, "t_ref")
    ref = as_matrix(ref_poses, "ref_poses", (t_ref.shape[0], 3))
    if not window > 0:
        raise InputError(f"window must be positive [s], got {window!r}")
    R = np.diag([0.05, 0.05, 0.03]) ** 2 if R is None else as_matrix(R, "R", (3, 3))
    belief = prior or Gaussian(np.array([1.0, 1.0, 0.0]), np.diag([0.3, 0.3, 0.1]) ** 2)
    lo, hi = max(t_ref[0], t_cmd[0]), min(t_ref[-1], t_cmd[-1])
    edges = np.searchsorted(t_ref, np.arange(lo, hi, window))
    edges = np.unique(np.clip(edges, 0, len(t_ref) - 1))
    nis, rejected = [], 0
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        dt, held = _held(t_cmd, cmd, t_ref[a], t_ref[b])
        if len(dt) == 0:
            continue
        if Q is not None:
            belief = Gaussian(belief.mean, belief.cov + as_matrix(Q, "Q", (3, 3)))
        z = se2.relative(ref[a], ref[b])
        belief, info = ekf.update(belief, z, _Segment(dt, held), R, gate=gate)
        nis.append(info.nis)
        rejected += not info.accepted
    if not nis:
        raise InputError("no reference window overlaps the commands")
    return VelocityCalibration(belief.mean, belief.cov, np.array(nis), len(nis), rejected)


@dataclass(frozen=True)
class _Segment:
    """h(p): the relative pose [dx, dy, dtheta] of held commands integrated with parameters p."""

    dt: np.ndarray
    commands: np.ndarray

    def h(self, p) -> np.ndarray:
        v, w = apply_velocity_calibration(p, self.commands[:, 0], self.commands[:, 1])
        return integrate_held(v, w, self.dt)

    def residual(self, z, zhat) -> np.ndarray:
        d = z - zhat
        d[..., 2] = wrap(d[..., 2])
        return d


def integrate_held(v, omega, dt) -> np.ndarray:
    """The pose [x, y, theta] (3,) reached from the origin by velocities v, omega (K,) held for dt (K,),
    each step an exact arc (vectorized: headings by cumulative sum, then chords)."""
    ds, dth = v * dt, omega * dt
    heading = np.concatenate([[0.0], np.cumsum(dth)])
    mid = heading[:-1] + 0.5 * dth
    chord = ds * np.sinc(0.5 * dth / np.pi)
    return np.array([np.sum(chord * np.cos(mid)), np.sum(chord * np.sin(mid)), wrap(heading[-1])])


def _held(t_cmd, cmd, ta: float, tb: float):
    """Durations (K,) and commands (K, 2) of the held commands over [ta, tb]."""
    i0 = max(np.searchsorted(t_cmd, ta, side="right") - 1, 0)
    i1 = np.searchsorted(t_cmd, tb, side="left")
    times = np.concatenate([[ta], t_cmd[i0 + 1 : i1], [tb]])
    if t_cmd[i0] > ta:
        return np.empty(0), np.empty((0, 2))
    return np.diff(times), cmd[i0:i1]
