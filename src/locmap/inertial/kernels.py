"""The compiled inner loops of the inertial filter (numba): the strapdown recursion over a block of IMU
samples, the error covariance through a block's sub-steps, and the Kalman update.

Why compiled: the filter runs at the IMU's 200 Hz and stops for an aiding update a few times a second, so
its work comes in blocks of tens of samples whose per-call cost in numpy (array creation, broadcasting) is
many times their arithmetic. Sequential loops over 3 x 3 products, written out, and 15 x 15 BLAS products
remove that cost. The equations are those of ``mechanization`` and ``errorstate``, which document them; the
functions here take and return plain arrays and do no validation (their callers do). Compiled on first use
and cached on disk (``cache=True``).
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["covariance_steps", "joseph_update", "mechanize", "propagate", "rodrigues", "substep_ends"]

N = 15  # error states: dp, dv, phi, dba, dbg (errorstate)


@njit(cache=True)
def rodrigues(phi):
    """exp([phi x]) (3, 3) of a rotation vector (3,): I + (sin t / t) K + ((1 - cos t) / t^2) K^2, with the
    series below t = 1e-4."""
    t2 = phi[0] * phi[0] + phi[1] * phi[1] + phi[2] * phi[2]
    if t2 < 1e-8:
        a, b = 1.0 - t2 / 6.0, 0.5 - t2 / 24.0
    else:
        t = np.sqrt(t2)
        a, b = np.sin(t) / t, (1.0 - np.cos(t)) / t2
    x, y, z = phi[0], phi[1], phi[2]
    out = np.empty((3, 3))
    out[0, 0] = 1.0 - b * (y * y + z * z)
    out[1, 1] = 1.0 - b * (x * x + z * z)
    out[2, 2] = 1.0 - b * (x * x + y * y)
    out[0, 1], out[1, 0] = -a * z + b * x * y, a * z + b * x * y
    out[0, 2], out[2, 0] = a * y + b * x * z, -a * y + b * x * z
    out[1, 2], out[2, 1] = -a * x + b * y * z, a * x + b * y * z
    return out


@njit(cache=True)
def _mul(A, B):
    out = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            out[i, j] = A[i, 0] * B[0, j] + A[i, 1] * B[1, j] + A[i, 2] * B[2, j]
    return out


@njit(cache=True)
def _apply(A, x):
    out = np.empty(3)
    for i in range(3):
        out[i] = A[i, 0] * x[0] + A[i, 1] * x[1] + A[i, 2] * x[2]
    return out


@njit(cache=True)
def mechanize(p0, v0, R0, gyro, accel, dt, w_ie, g0, G, p_g):
    """Strapdown steps 1-3 of ``mechanization`` over N samples from (p0, v0, R0): bias-corrected ``gyro``,
    ``accel`` (N, 3), intervals ``dt`` (N,), Earth rate ``w_ie`` (3,) in n; gravity at each interval's
    middle from its first-order expansion g0 + G (p - p_g) (G the gradient (3, 3) at p_g). Returns the
    states after each sample p, v (N, 3), R (N, 3, 3) and the mid-interval specific force in n (N, 3)."""
    n = dt.shape[0]
    p, v = np.empty((n, 3)), np.empty((n, 3))
    R, f_nav = np.empty((n, 3, 3)), np.empty((n, 3))
    earth = w_ie[0] != 0.0 or w_ie[1] != 0.0 or w_ie[2] != 0.0
    pk, vk, Rk = p0.copy(), v0.copy(), R0.copy()
    for k in range(n):
        h = dt[k]
        half = rodrigues(0.5 * h * gyro[k])
        mid = _mul(Rk, half)
        Rn = _mul(mid, half)
        if earth:
            mid = _mul(rodrigues(-0.5 * h * w_ie), mid)
            Rn = _mul(rodrigues(-h * w_ie), Rn)
            vk_rot = _apply(rodrigues(-2.0 * h * w_ie), vk)
        else:
            vk_rot = vk
        f = _apply(mid, accel[k])
        g = g0 + _apply(G, pk + 0.5 * h * vk - p_g)
        vn = vk_rot + (f + g) * h
        pk = pk + 0.5 * (vk + vn) * h
        vk, Rk = vn, Rn
        p[k], v[k], R[k], f_nav[k] = pk, vk, Rk, f
    return p, v, R, f_nav


@njit(cache=True)
def covariance_steps(P, R, f_nav, spans, w_ie, q, tau_a, tau_g):
    """P through M sub-steps: at each, F of ``errorstate.error_dynamics`` at attitude ``R[j]`` and specific
    force ``f_nav[j]``, Phi = I + F dt + (F dt)^2 / 2 and P <- Phi (P + Q dt / 2) Phi^T + Q dt / 2, the
    trapezoid Qd of ``errorstate.discretize`` with G Qc G^T = diag(q) (15,) (isotropic densities make it
    independent of the attitude). Returns P after each sub-step (M, 15, 15) and each Phi (M, 15, 15)."""
    m = spans.shape[0]
    Ps, Phis = np.empty((m, N, N)), np.empty((m, N, N))
    W = np.zeros((3, 3))
    W[0, 1], W[0, 2], W[1, 2] = -w_ie[2], w_ie[1], -w_ie[0]
    W[1, 0], W[2, 0], W[2, 1] = w_ie[2], -w_ie[1], w_ie[0]
    Pk = P.copy()
    for j in range(m):
        h = spans[j]
        F = np.zeros((N, N))
        f = f_nav[j]
        for i in range(3):
            F[i, 3 + i] = h
            F[9 + i, 9 + i] = -h / tau_a
            F[12 + i, 12 + i] = -h / tau_g
            for c in range(3):
                F[3 + i, 3 + c] = -2.0 * W[i, c] * h
                F[6 + i, 6 + c] = -W[i, c] * h
                F[3 + i, 9 + c] = -R[j, i, c] * h
                F[6 + i, 12 + c] = -R[j, i, c] * h
        F[3, 7], F[3, 8] = f[2] * h, -f[1] * h  # -[f x] h
        F[4, 6], F[4, 8] = -f[2] * h, f[0] * h
        F[5, 6], F[5, 7] = f[1] * h, -f[0] * h
        Phi = np.eye(N) + F + 0.5 * np.dot(F, F)
        half = Pk.copy()
        for i in range(N):
            half[i, i] += 0.5 * q[i] * h
        Pk = np.dot(np.dot(Phi, half), Phi.T)
        for i in range(N):
            Pk[i, i] += 0.5 * q[i] * h
        Pk = 0.5 * (Pk + Pk.T)
        Ps[j], Phis[j] = Pk, Phi
    return Ps, Phis


@njit(cache=True)
def substep_ends(dt, step):
    """End indices (exclusive) of consecutive groups of samples spanning about ``step`` seconds each, the
    last group ending with the last sample: a group ends where the elapsed time passes a multiple of step."""
    n = dt.shape[0]
    ends = np.empty(n + 1, np.int64)
    m, elapsed = 0, 0.0
    k_prev = -1
    for i in range(n):
        elapsed += dt[i]
        k = int(np.floor(elapsed / step - 1e-9))
        if i > 0 and k > k_prev:
            ends[m] = i
            m += 1
        k_prev = k
    ends[m] = n
    return ends[: m + 1]


@njit(cache=True)
def propagate(p0, v0, R0, P, ba, bg, t0, t, gyro, accel, w_ie, g0, G, p_g, step, q, tau_a, tau_g):
    """The filter's prediction from time ``t0`` over raw IMU samples stamped ``t`` (N,) with biases ``ba``,
    ``bg`` removed (``mechanize``): the covariance through sub-steps of about ``step`` seconds
    (``substep_ends``), each linearized at its middle sample's attitude and its mean specific force
    (``covariance_steps``), and the biases decaying as Gauss-Markov processes. Returns, at the M sub-step
    ends, the sample indices (M,), p, v (M, 3), R (M, 3, 3), P (M, 15, 15), Phi (M, 15, 15), ba, bg (M, 3),
    and the last attitude re-orthonormalized by one Newton step of the polar decomposition,
    R (3 I - R^T R) / 2; all empty where the stamps do not increase past t0."""
    n = t.shape[0]
    dt = np.empty(n)
    prev = t0
    for i in range(n):
        dt[i] = t[i] - prev
        prev = t[i]
        if not dt[i] > 0.0:
            e = np.empty((0, 3))
            return (
                np.empty(0, np.int64),
                e,
                e,
                np.empty((0, 3, 3)),
                np.empty((0, N, N)),
                np.empty((0, N, N)),
                e,
                e,
                R0,
            )
    p, v, R, f_nav = mechanize(p0, v0, R0, gyro - bg, accel - ba, dt, w_ie, g0, G, p_g)
    ends = substep_ends(dt, step)
    m = ends.shape[0]
    spans, f_mean = np.zeros(m), np.zeros((m, 3))
    R_mid = np.empty((m, 3, 3))
    bas, bgs = np.empty((m, 3)), np.empty((m, 3))
    start, elapsed = 0, 0.0
    for j in range(m):
        for i in range(start, ends[j]):
            spans[j] += dt[i]
            f_mean[j] += f_nav[i]
        f_mean[j] /= ends[j] - start
        R_mid[j] = R[(start + ends[j] - 1) // 2]
        elapsed += spans[j]
        bas[j], bgs[j] = ba * np.exp(-elapsed / tau_a), bg * np.exp(-elapsed / tau_g)
        start = ends[j]
    Ps, Phis = covariance_steps(P, R_mid, f_mean, spans, w_ie, q, tau_a, tau_g)
    last = ends - 1
    Rl = R[n - 1]
    R_end = 0.5 * _mul(Rl, 3.0 * np.eye(3) - _mul(Rl.T.copy(), Rl))
    return last, p[last], v[last], R[last], Ps, Phis, bas, bgs, R_end


@njit(cache=True)
def joseph_update(P, H, R, residual):
    """The EKF update of P (15, 15) by innovation ``residual`` (k,), Jacobian H (k, 15), noise R (k, k):
    S = H P H^T + R, K = P H^T S^-1, dx = K nu, NIS nu^T S^-1 nu, log det S, and the Joseph form
    (I - K H) P (I - K H)^T + K R K^T. Returns dx, P+, S, K, nis, logdet."""
    PHt = np.dot(P, H.T)
    S = np.dot(H, PHt) + R
    S_inv = np.linalg.inv(S)
    K = np.dot(PHt, S_inv)
    nis = np.dot(residual, np.dot(S_inv, residual))
    IKH = np.eye(N) - np.dot(K, H)
    Pn = np.dot(np.dot(IKH, P), IKH.T) + np.dot(np.dot(K, R), K.T)
    return np.dot(K, residual), 0.5 * (Pn + Pn.T), S, K, nis, np.log(np.linalg.det(S))
