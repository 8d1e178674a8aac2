"""A GNSS navigation filter: EKF over epochs of pseudoranges and, where present, pseudorange rates (Doppler).

State (``STATE_LABELS``) x = [p (3), v (3), c b, c d]: ECEF position [m] and velocity [m/s], receiver clock
bias [m] and drift [m/s]. Between epochs dt apart the position and the clock each follow a random walk of
their rate (white acceleration of spectral density q_a [m^2/s^3] per axis; white clock-drift noise q_d
[m^2/s^3] and bias noise q_b [m^2/s]): F = [[I, dt I], [0, I]] per pair, and per axis Q = q_a [[dt^3/3,
dt^2/2], [dt^2/2, dt]], for the clock Q = [[q_b dt + q_d dt^3/3, q_d dt^2/2], [q_d dt^2/2, q_d dt]] (Brown and
Hwang, Introduction to Random Signals and Applied Kalman Filtering, 4th ed., 9.3). Measurements: rho_i = |s_i
- p| + c b with the satellites rotated by the Earth's turn during the signal's flight
(``locmap.positioning.spp.earth_rotated``), and rho_dot_i = e_i . (v_s,i - v) + c d with e_i the unit vector
from the receiver to satellite i; Jacobian rows [-e_i, 0, 1, 0] and [0, -e_i, 0, 1]. The update is
``locmap.estimation.ekf.update`` on the epoch's stacked measurements.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..estimation import ekf, kalman
from ..estimation.gaussian import Gaussian
from .multilateration import multilaterate
from .spp import earth_rotated

__all__ = ["FilterRun", "PseudorangeRates", "STATE_LABELS", "gnss_ekf", "transition"]

STATE_LABELS = ("x", "y", "z", "vx", "vy", "vz", "clock_bias", "clock_drift")


def transition(
    dt: float, accel_psd: float, bias_psd: float, drift_psd: float
) -> tuple[np.ndarray, np.ndarray]:
    """F ``(8, 8)`` and Q ``(8, 8)`` over ``dt`` seconds (module docstring)."""
    F = np.eye(8)
    F[0:3, 3:6] = dt * np.eye(3)
    F[6, 7] = dt
    Q = np.zeros((8, 8))
    pv = accel_psd * np.array([[dt**3 / 3.0, dt**2 / 2.0], [dt**2 / 2.0, dt]])
    for axis in range(3):
        idx = np.ix_([axis, axis + 3], [axis, axis + 3])
        Q[idx] = pv
    Q[6:8, 6:8] = drift_psd * np.array([[dt**3 / 3.0, dt**2 / 2.0], [dt**2 / 2.0, dt]])
    Q[6, 6] += bias_psd * dt
    return F, Q


@dataclass(frozen=True)
class PseudorangeRates:
    """The measurement model of one epoch: ``satellites`` ``(M, 3)`` [m ECEF at transmission] give
    pseudoranges; ``rate_satellites`` ``(K, 3)`` with velocities ``rate_velocities`` ``(K, 3)`` [m/s ECEF]
    give pseudorange rates (K may be 0). h stacks the M ranges, then the K rates."""

    satellites: np.ndarray
    rate_satellites: np.ndarray
    rate_velocities: np.ndarray

    def h_and_jacobian(self, x):
        p, v = x[:3], x[3:6]
        s = earth_rotated(self.satellites, p)
        d = s - p
        r = np.linalg.norm(d, axis=1)
        e = d / r[:, None]
        m, k = len(s), len(self.rate_satellites)
        H = np.zeros((m + k, 8))
        H[:m, 0:3] = -e
        H[:m, 6] = 1.0
        z = np.empty(m + k)
        z[:m] = r + x[6]
        if k:
            dr = self.rate_satellites - p
            er = dr / np.linalg.norm(dr, axis=1)[:, None]
            z[m:] = np.sum(er * (self.rate_velocities - v), axis=1) + x[7]
            H[m:, 3:6] = -er
            H[m:, 7] = 1.0
        return z, H


@dataclass(frozen=True)
class FilterRun:
    """The filter's posterior per epoch: ``mean`` ``(N, 8)``, ``cov`` ``(N, 8, 8)``, the update's ``nis``
    ``(N,)`` and its degrees of freedom ``dof`` ``(N,)`` (measurements used)."""

    mean: np.ndarray
    cov: np.ndarray
    nis: np.ndarray
    dof: np.ndarray


def gnss_ekf(
    t,
    satellites,
    pseudoranges,
    sigmas,
    *,
    rate_satellites=None,
    rate_velocities=None,
    rates=None,
    rate_sigmas=None,
    accel_psd: float = 1.0,
    bias_psd: float = 1.0,
    drift_psd: float = 0.1,
    start_velocity_std: float = 10.0,
) -> FilterRun:
    """Filter epochs at times ``t`` ``(N,)`` [s]: per epoch ``satellites[k]`` ``(M_k, 3)``,
    ``pseudoranges[k]`` and ``sigmas[k]`` ``(M_k,)`` [m]; optionally ``rate_satellites[k]`` ``(K_k, 3)`` with
    ``rate_velocities[k]``, ``rates[k]`` and ``rate_sigmas[k]`` (pseudorange rates [m/s]). The filter starts
    at the first epoch's least-squares fix and its covariance, with zero velocity and drift of standard
    deviation ``start_velocity_std`` [m/s]. Process noise densities as in the module docstring."""
    t = np.asarray(t, dtype=float)
    n = len(t)
    if not (len(satellites) == len(pseudoranges) == len(sigmas) == n):
        raise InputError("satellites, pseudoranges and sigmas need one entry per epoch of t")
    with_rates = rates is not None
    fix = multilaterate(satellites[0], pseudoranges[0], sigmas[0], earth_rotation=True)
    mean = np.concatenate([fix.x[:3], np.zeros(3), [fix.x[3], 0.0]])
    cov = np.diag(np.r_[np.zeros(3), np.full(3, start_velocity_std**2), 0.0, start_velocity_std**2])
    idx = [0, 1, 2, 6]
    cov[np.ix_(idx, idx)] = fix.cov
    belief = Gaussian(mean, cov)
    means, covs, nis, dof = np.empty((n, 8)), np.empty((n, 8, 8)), np.full(n, np.nan), np.zeros(n, int)
    for k in range(n):
        if k > 0:
            F, Q = transition(t[k] - t[k - 1], accel_psd, bias_psd, drift_psd)
            belief = kalman.predict(belief, F, Q)
        rs = np.asarray(rate_satellites[k] if with_rates else np.zeros((0, 3)), dtype=float)
        rv = np.asarray(rate_velocities[k] if with_rates else np.zeros((0, 3)), dtype=float)
        z = np.concatenate(
            [np.asarray(pseudoranges[k], float), np.asarray(rates[k] if with_rates else [], float)]
        )
        sd = np.concatenate(
            [np.asarray(sigmas[k], float), np.asarray(rate_sigmas[k] if with_rates else [], float)]
        )
        model = PseudorangeRates(np.asarray(satellites[k], float), rs, rv)
        belief, info = ekf.update(belief, z, model, np.diag(sd**2))
        means[k], covs[k], nis[k], dof[k] = belief.mean, belief.cov, info.nis, len(z)
    return FilterRun(means, covs, nis, dof)
