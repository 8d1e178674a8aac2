"""Receiver velocity from pseudorange rates (Doppler), and per-epoch fixes smoothed over epochs with it.

Velocity: a pseudorange rate corrected for the satellite clock drift, rho_dot_i + c d_s,i, is
e_i . (v_s,i - v) + c d with e_i the unit vector from the receiver at p to satellite i, v_s,i the satellite's
ECEF velocity, v the receiver's and c d its clock drift [m/s]; y_i = rho_dot_i + c d_s,i - e_i . v_s,i is then
linear in [v, c d] with Jacobian rows [-e_i, 1] (Kaplan and Hegarty, Understanding GPS, 2nd ed., 2.5.2).
It is solved by weighted least squares with the reported rate sigmas, which (like the pseudoranges') are
right up to a common factor k >= 1 estimated from the residuals, and with the Cauchy loss at 2.3849 k sigma
against a rate outlier (``locmap.positioning.multilateration.multilaterate`` with ``estimate_scale``).

Smoother: the position moves between epochs k and k + 1, dt apart, by the trapezoid of the measured
velocities, p_k+1 = p_k + dt (v_k + v_k+1) / 2 + w_k with w_k ~ N(0, dt^2 (V_k + V_k+1) / 4 + q dt I) (V the
velocity covariances, q [m^2/s] the white noise of what the trapezoid misses), and each epoch's fix z_k =
p_k + n_k, n_k ~ N(0, P_k) with P_k the fix's covariance. A Kalman filter forward and the Rauch-Tung-Striebel
smoother backward (``locmap.estimation.smoother``) give every epoch the estimate from all fixes: the fixes'
independent errors average out while the Doppler, a hundred times finer than the code, carries the motion.
Where an epoch has no velocity, the two epochs around the step are left uncoupled.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from ..estimation.kalman import predict_arrays, update_arrays
from ..estimation.smoother import rts_smooth
from .fix import Fix, check_beacons, sigmas, weighted_fix
from .multilateration import fit_scaled

__all__ = ["doppler_velocity", "velocity_smoothed"]

_CAUCHY = 2.3849  # the Cauchy loss's 95 %-efficiency scale [sigma]
_UNCOUPLED = 1e12  # [m^2] the step variance between epochs without a velocity


def doppler_velocity(position, satellites, sat_velocity, rates, sigma) -> Fix:
    """``[vx, vy, vz, c d]`` [m/s ECEF] from pseudorange rates ``rates`` ``(M,)`` [m/s] already corrected for
    the satellite clock drift, satellites ``(M, 3)`` [m ECEF] with velocities ``sat_velocity`` ``(M, 3)``
    [m/s], receiver at ``position`` ``(3,)``; ``sigma`` the rate noise [m/s] (module docstring), M >= 4.
    ``Fix.sigma_scale`` is the estimated factor k, already in ``Fix.cov``."""
    s, y = check_beacons(satellites, rates, "rates", dims=(3,), minimum=4)
    vs = np.asarray(sat_velocity, dtype=float)
    if vs.shape != s.shape:
        raise InputError(f"sat_velocity must have the shape of satellites {s.shape}, got {vs.shape}")
    sig = sigmas(sigma, len(y))
    e = s - np.asarray(position, dtype=float)
    e /= np.linalg.norm(e, axis=1)[:, None]
    H = np.column_stack([-e, np.ones(len(y))])
    y = y - np.sum(e * vs, axis=1)

    def fit(k, start):
        return weighted_fix(
            lambda x: y - H @ x,
            lambda x: H,
            np.zeros(4) if start is None else start,
            k * sig,
            loss="cauchy",
            loss_scale=_CAUCHY,
            tol=1e-10,
            max_iter=50,
        )

    return fit_scaled(fit, sig, 4)


def velocity_smoothed(t, fixes, fix_cov, velocity, velocity_cov, q: float = 0.01):
    """Smoothed positions ``(N, 3)`` and covariances ``(N, 3, 3)`` at times ``t`` ``(N,)`` [s] from fixes
    ``(N, 3)`` [m] with covariances ``fix_cov`` ``(N, 3, 3)`` and velocities ``(N, 3)`` [m/s] with
    ``velocity_cov`` ``(N, 3, 3)`` (NaN rows: no velocity) in one frame; ``q`` [m^2/s] (module docstring)."""
    t = np.asarray(t, dtype=float)
    z, R = np.asarray(fixes, dtype=float), np.asarray(fix_cov, dtype=float)
    v, V = np.asarray(velocity, dtype=float), np.asarray(velocity_cov, dtype=float)
    n = len(t)
    if z.shape != (n, 3) or R.shape != (n, 3, 3) or v.shape != (n, 3) or V.shape != (n, 3, 3):
        raise InputError(f"fixes, velocities (N, 3) and covariances (N, 3, 3) must match t's N = {n}")
    if np.any(np.diff(t) <= 0.0) or not q > 0.0:
        raise InputError("t must increase and q be positive")
    known = np.all(np.isfinite(v), axis=1) & np.all(np.isfinite(V), axis=(1, 2))
    I3 = np.eye(3)
    xf, Pf, xp, Pp = np.empty((n, 3)), np.empty((n, 3, 3)), np.empty((n, 3)), np.empty((n, 3, 3))
    x, P = z[0], R[0]
    xp[0], Pp[0] = z[0], R[0] + _UNCOUPLED * I3
    for k in range(n):
        if k:
            dt = t[k] - t[k - 1]
            if known[k] and known[k - 1]:
                Q, step = dt**2 * (V[k] + V[k - 1]) / 4.0 + q * dt * I3, dt * (v[k] + v[k - 1]) / 2.0
            else:
                Q, step = _UNCOUPLED * I3, np.zeros(3)
            x, P = predict_arrays(x, P, I3, Q, step)
            xp[k], Pp[k] = x, P
            x, P, _ = update_arrays(x, P, z[k], I3, R[k], "joseph", None)
        xf[k], Pf[k] = x, P
    return rts_smooth(xf, Pf, xp, Pp, I3)
