"""Strapdown mechanization in the ENU navigation frame (``navframe``), vectorized over a block of samples.

The IMU gives specific force f^b [m/s^2] and angular rate omega_ib^b [rad/s]; sample k stands for the interval
(t_{k-1}, t_k] of length dt_k that ends at its stamp. In the Earth-fixed frame n (rotating at omega_ie^n):

    C_dot = C [omega_ib^b x] - [omega_ie^n x] C,   v_dot = C f^b - 2 omega_ie^n x v + g^n(p),   p_dot = v.

One step, in this order (the lecture's strapdown loop, with exact rotations):

1. attitude: C_k = exp(-omega_ie dt_k) C_{k-1} exp(omega_k dt_k), both exponentials exact (Rodrigues), so
   a constant rate is integrated without error;
2. velocity: v_k = exp(-2 omega_ie dt_k) v_{k-1} + (C_mid f_k + g) dt_k with the mid-interval attitude
   C_mid = exp(-omega_ie dt_k / 2) C_{k-1} exp(omega_k dt_k / 2) (exact for a constant rate and force) and
   gravity at the block's first position, or, where the block moves more than ``GRAVITY_HOLD`` metres (its
   direction turns by 1.6e-7 rad and its size changes by 3e-6 m/s^2 per metre), a second pass with gravity
   at each sample's mid-interval position from the first;
3. position: p_k = p_{k-1} + (v_{k-1} + v_k) dt_k / 2 (trapezoid: exact for constant acceleration).

Because the Earth-rate rotations about one fixed axis commute with everything else in the recursion, each
step's product is a prefix product: ``strapdown`` forms all N steps of a block with a log2(N)-depth scan and
cumulative sums instead of a Python loop over samples.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._checks import as_matrix, as_vector
from ..errors import InputError
from .navframe import NavFrame

__all__ = ["Block", "NavState", "prefix_products", "rotations", "strapdown"]

GRAVITY_HOLD = 1.0  # [m] of motion in a block beyond which gravity is re-evaluated per sample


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
    ``gravity``: g^n (3,) at the block's start if the caller holds it (None: evaluated at ``state.p``)."""
    gyro = as_matrix(gyro, "gyro", (None, 3))
    n = gyro.shape[0]
    accel = as_matrix(accel, "accel", (n, 3))
    dt = as_vector(np.broadcast_to(np.asarray(dt, dtype=float), (n,)), "dt", n)
    if n == 0:
        raise InputError("strapdown needs at least one sample")
    if np.any(dt <= 0):
        raise InputError("dt must be positive")
    rot = gyro * dt[:, None]
    body = prefix_products(rotations(rot))  # exp(w_1 dt_1) ... exp(w_k dt_k)
    prev_body = np.concatenate([np.eye(3)[None], body[:-1]])
    T = np.cumsum(dt)
    w_ie = frame.omega_ie
    R = state.R @ body
    mid = state.R @ prev_body @ rotations(0.5 * rot)
    E2 = None
    if frame.earth_rate:
        R = rotations(-w_ie[None] * T[:, None]) @ R  # exp(-omega_ie T_k) C_0 ...
        mid = rotations(-w_ie[None] * (T - 0.5 * dt)[:, None]) @ mid
        E2 = rotations(-2.0 * w_ie[None] * T[:, None])
    f_nav = np.einsum("kij,kj->ki", mid, accel)
    g = frame.gravity(state.p) if gravity is None else gravity
    p, v = _translate(state, f_nav + g, E2, dt)
    if np.max(np.abs(p - state.p)) > GRAVITY_HOLD:
        p, v = _translate(
            state, f_nav + frame.gravity(0.5 * (p + np.concatenate([state.p[None], p[:-1]]))), E2, dt
        )
    return Block(p, v, R, f_nav, dt)


def _translate(state: NavState, a, E2, dt):
    """Steps 2 and 3 for accelerations ``a`` (N, 3): v_k = E(2T_k) v_0 + sum_j E(2(T_k - T_j)) a_j dt_j with
    E(s) = exp(-omega_ie s), as a cumulative sum in E(-2T_j), then the trapezoid in p."""
    if E2 is None:  # no Earth rate: E = I
        v = state.v + np.cumsum(a * dt[:, None], axis=0)
    else:
        v = np.einsum("kij,kj->ki", E2, state.v + np.cumsum(np.einsum("kji,kj->ki", E2, a * dt[:, None]), 0))
    prev_v = np.concatenate([state.v[None], v[:-1]])
    return state.p + np.cumsum(0.5 * (prev_v + v) * dt[:, None], axis=0), v


def rotations(phi: np.ndarray) -> np.ndarray:
    """exp([phi x]) (N, 3, 3) of rotation vectors (N, 3) by Rodrigues, I + (sin t / t) K + ((1 - cos t) / t^2)
    K^2, with the series below t = 1e-4 (``so3.exp`` without its general batch checks, for the inner loop)."""
    t2 = np.einsum("ki,ki->k", phi, phi)
    small = t2 < 1e-8
    t = np.sqrt(np.where(small, 1.0, t2))
    a = np.where(small, 1.0 - t2 / 6.0, np.sin(t) / t)
    b = np.where(small, 0.5 - t2 / 24.0, (1.0 - np.cos(t)) / (t * t))
    K = np.zeros((phi.shape[0], 3, 3))
    K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -phi[:, 2], phi[:, 1], -phi[:, 0]
    K[:, 1, 0], K[:, 2, 0], K[:, 2, 1] = phi[:, 2], -phi[:, 1], phi[:, 0]
    return np.eye(3) + a[:, None, None] * K + b[:, None, None] * (K @ K)


def prefix_products(M: np.ndarray) -> np.ndarray:
    """Ordered prefix products M_0, M_0 M_1, ..., M_0 ... M_{N-1} of matrices (N, d, d), Hillis-Steele."""
    P = np.array(M, dtype=float, copy=True)
    s = 1
    while s < P.shape[0]:
        P[s:] = P[:-s] @ P[s:]
        s *= 2
    return P
