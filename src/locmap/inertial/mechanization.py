"""Strapdown mechanization in the ENU navigation frame (``navframe``), vectorized over a block of samples.

The IMU gives specific force f^b [m/s^2] and angular rate omega_ib^b [rad/s]; sample k stands for the interval
(t_{k-1}, t_k] of length dt_k that ends at its stamp. In the Earth-fixed frame n (rotating at omega_ie^n):

    C_dot = C [omega_ib^b x] - [omega_ie^n x] C,   v_dot = C f^b - 2 omega_ie^n x v + g^n(p),   p_dot = v.

One step, in this order (the lecture's strapdown loop, with exact rotations):

1. attitude: C_k = exp(-omega_ie dt_k) C_{k-1} exp(omega_k dt_k), both exponentials exact (Rodrigues), so
   a constant rate is integrated without error;
2. velocity: v_k = exp(-2 omega_ie dt_k) v_{k-1} + (C_mid f_k + g) dt_k with the mid-interval attitude
   C_mid = exp(-omega_ie dt_k / 2) C_{k-1} exp(omega_k dt_k / 2) (exact for a constant rate and force) and
   gravity at the interval's middle, p_{k-1} + v_{k-1} dt_k / 2, from its first-order expansion about the
   block's first position (normal gravity's curvature is g / R_E^2 ~ 2.4e-13 s^-2 m^-1, so the expansion
   is good to 1e-6 m/s^2 over 2 km);
3. position: p_k = p_{k-1} + (v_{k-1} + v_k) dt_k / 2 (trapezoid: exact for constant acceleration).

The recursion runs compiled (``kernels.mechanize``), one sample after the other.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._checks import as_matrix, as_vector
from ..errors import InputError
from .kernels import mechanize
from .navframe import NavFrame

__all__ = ["Block", "NavState", "strapdown"]

GRAVITY_HOLD = 1000.0  # [m] the filter re-expands gravity once its position has moved this far


@dataclass(frozen=True)
class NavState:
    """Position ``p`` (3,) [m ENU], velocity ``v`` (3,) [m/s ENU] and attitude ``R`` (3, 3) = C_b^n."""

    p: np.ndarray
    v: np.ndarray
    R: np.ndarray

    def __post_init__(self):
        object.__setattr__(self, "p", as_vector(self.p, "p", 3))
        object.__setattr__(self, "v", as_vector(self.v, "v", 3))
        R = as_matrix(self.R, "R", (3, 3))
        if np.max(np.abs(R.T @ R - np.eye(3))) > 1e-6 or np.linalg.det(R) <= 0:
            raise InputError("R must be a rotation matrix (C_b^n)")
        object.__setattr__(self, "R", R)

    @classmethod
    def _trusted(cls, p, v, R) -> NavState:
        """Build without validation, for the filter's hot path (its states are valid by construction)."""
        s = object.__new__(cls)
        s.__dict__.update(p=p, v=v, R=R)
        return s


@dataclass(frozen=True)
class Block:
    """Mechanized states after each of N samples: ``p``, ``v`` (N, 3), ``R`` (N, 3, 3), ``f_nav`` (N, 3) the
    specific force rotated into n at mid-interval [m/s^2] (the error model's input), and ``dt`` (N,)."""

    p: np.ndarray
    v: np.ndarray
    R: np.ndarray
    f_nav: np.ndarray
    dt: np.ndarray

    def last(self) -> NavState:
        """The state after the block's last sample, its attitude re-orthonormalized by one Newton step of
        the polar decomposition, R (3 I - R^T R) / 2 (the rounding of a block is ~1e-15)."""
        R = self.R[-1]
        return NavState._trusted(self.p[-1].copy(), self.v[-1].copy(), R @ (1.5 * np.eye(3) - 0.5 * R.T @ R))


def strapdown(state: NavState, gyro, accel, dt, frame: NavFrame, gravity=None) -> Block:
    """Mechanize ``N`` samples from ``state``: ``gyro`` omega_ib^b (N, 3) [rad/s] and ``accel`` f^b (N, 3)
    [m/s^2], already corrected for biases, over intervals ``dt`` (N,) [s] (module docstring, steps 1-3).
    ``gravity``: (g^n (3,), its gradient (3, 3), the point (3,) they hold at) if the caller holds them
    (None: ``frame.gravity_expansion`` at ``state.p``)."""
    gyro = as_matrix(gyro, "gyro", (None, 3))
    n = gyro.shape[0]
    accel = as_matrix(accel, "accel", (n, 3))
    dt = as_vector(np.broadcast_to(np.asarray(dt, dtype=float), (n,)), "dt", n)
    if n == 0:
        raise InputError("strapdown needs at least one sample")
    if np.any(dt <= 0):
        raise InputError("dt must be positive")
    g, G, at = frame.gravity_expansion(state.p) if gravity is None else gravity
    p, v, R, f_nav = mechanize(state.p, state.v, state.R, gyro, accel, dt, frame.omega_ie, g, G, at)
    return Block(p, v, R, f_nav, dt)
