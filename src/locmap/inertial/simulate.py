"""A ground vehicle on a figure-eight with its IMU and GNSS readings, for tests and Monte Carlo.

The vehicle drives p(t) = [a sin(w t), b sin(2 w t), c sin(w t / 2)] [m ENU] with its forward axis along the
velocity (yaw = atan2(v_n, v_e), pitch = -atan2(v_u, |v_h|), so the non-holonomic constraint holds exactly)
and a small roll oscillation; C_b^n = Rz(yaw) Ry(pitch) Rx(roll). The ideal IMU reads
omega_ib^b = vee(C^T C_dot) + C^T omega_ie^n and f^b = C^T (a - g^n(p) + 2 omega_ie^n x v), at the middle of
each sample's interval (the interval mean to second order). Biases are constant draws; white noise has the
stated densities.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..geometry import so3
from .navframe import NavFrame

__all__ = ["FigureEight", "SimulatedRun", "simulate_run"]


@dataclass(frozen=True)
class FigureEight:
    """The figure-eight's size ``a``, ``b``, ``c`` [m], rate ``w`` [rad/s], roll amplitude [rad]."""

    a: float = 60.0
    b: float = 30.0
    c: float = 2.0
    w: float = 2 * np.pi / 120.0
    roll: float = 0.05

    def position(self, t):
        """p, v, a (N, 3) [m, m/s, m/s^2] at times ``t`` (N,)."""
        t = np.asarray(t, dtype=float)
        a, b, c, w = self.a, self.b, self.c, self.w
        s1, c1, s2, c2 = np.sin(w * t), np.cos(w * t), np.sin(2 * w * t), np.cos(2 * w * t)
        sh, ch = np.sin(0.5 * w * t), np.cos(0.5 * w * t)
        p = np.column_stack([a * s1, b * s2, c * sh])
        v = np.column_stack([a * w * c1, 2 * b * w * c2, 0.5 * c * w * ch])
        acc = np.column_stack([-a * w**2 * s1, -4 * b * w**2 * s2, -0.25 * c * w**2 * sh])
        return p, v, acc

    def attitude(self, t):
        """C_b^n (N, 3, 3) at times ``t``."""
        t = np.asarray(t, dtype=float)
        _, v, _ = self.position(t)
        yaw = np.arctan2(v[:, 1], v[:, 0])
        pitch = -np.arctan2(v[:, 2], np.hypot(v[:, 0], v[:, 1]))
        roll = self.roll * np.sin(0.3 * t)
        return so3.euler_to_matrix(np.column_stack([roll, pitch, yaw]))

    def imu(self, t, frame: NavFrame):
        """Ideal gyro omega_ib^b and accelerometer f^b (N, 3) at times ``t`` (see the module docstring)."""
        t = np.asarray(t, dtype=float)
        h = 1e-4
        R = self.attitude(t)
        Rdot = (self.attitude(t + h) - self.attitude(t - h)) / (2 * h)
        w_ie = frame.omega_ie
        gyro = so3.vee(np.swapaxes(R, 1, 2) @ Rdot) + np.einsum("kji,j->ki", R, w_ie)
        p, v, acc = self.position(t)
        force = acc - frame.gravity(p) + 2.0 * np.cross(w_ie, v)
        return gyro, np.einsum("kji,kj->ki", R, force)


@dataclass(frozen=True)
class SimulatedRun:
    """IMU samples ``t`` (N,), ``gyro``, ``accel`` (N, 3) (sample k covers (t_{k-1}, t_k]); true ``p``,
    ``v`` (N, 3) and ``R`` (N, 3, 3) at the stamps; constant biases ``ba``, ``bg``; GNSS ``gnss_t`` (M,) and
    antenna fixes ``gnss_p`` (M, 3) with noise std ``gnss_std`` [m] at lever arm ``lever`` [m, body]."""

    t: np.ndarray
    gyro: np.ndarray
    accel: np.ndarray
    p: np.ndarray
    v: np.ndarray
    R: np.ndarray
    ba: np.ndarray
    bg: np.ndarray
    gnss_t: np.ndarray
    gnss_p: np.ndarray
    gnss_std: float
    lever: np.ndarray


def simulate_run(
    path: FigureEight,
    frame: NavFrame,
    duration: float,
    rng: np.random.Generator,
    rate: float = 100.0,
    accel_noise: float = 0.0,
    gyro_noise: float = 0.0,
    accel_bias: float = 0.0,
    gyro_bias: float = 0.0,
    gnss_rate: float = 1.0,
    gnss_std: float = 0.5,
    lever=(0.0, 0.0, 0.0),
) -> SimulatedRun:
    """Simulate ``duration`` s of IMU at ``rate`` Hz with white noise densities ``accel_noise``
    [m/s/sqrt(s)], ``gyro_noise`` [rad/sqrt(s)], biases drawn N(0, ``accel_bias``^2), N(0, ``gyro_bias``^2)
    per axis, and GNSS fixes at ``gnss_rate`` Hz with std ``gnss_std`` [m] per axis."""
    if not isinstance(rng, np.random.Generator):
        raise InputError("rng must be a numpy.random.Generator")
    if not (duration > 0 and rate > 0 and gnss_rate > 0):
        raise InputError("duration, rate and gnss_rate must be positive")
    dt = 1.0 / rate
    t = dt * np.arange(1, int(round(duration * rate)) + 1)
    gyro, accel = path.imu(t - 0.5 * dt, frame)
    ba = accel_bias * rng.standard_normal(3)
    bg = gyro_bias * rng.standard_normal(3)
    n = t.shape[0]
    accel = accel + ba + accel_noise / np.sqrt(dt) * rng.standard_normal((n, 3))
    gyro = gyro + bg + gyro_noise / np.sqrt(dt) * rng.standard_normal((n, 3))
    p, v, _ = path.position(t)
    R = path.attitude(t)
    lever = np.asarray(lever, dtype=float)
    gnss_t = np.arange(1, int(np.floor(duration * gnss_rate)) + 1) / gnss_rate
    gp, _, _ = path.position(gnss_t)
    gnss_p = gp + path.attitude(gnss_t) @ lever + gnss_std * rng.standard_normal(gp.shape)
    return SimulatedRun(t, gyro, accel, p, v, R, ba, bg, gnss_t, gnss_p, gnss_std, lever)
