"""Multilateration with an unknown receiver clock bias: GNSS single-epoch positioning from pseudoranges.

The lecture's model: rho_i = |s_i - p| + c b + noise, with satellite positions s_i and the receiver position p
in ECEF [m] and the clock bias expressed in metres (c b). Weighted least squares by Gauss-Newton gives
[x, y, z, c b] and its covariance (H^T R^-1 H)^-1, H rows [-(s_i - p)^T / |s_i - p|, 1].

Reported pseudorange uncertainties (a receiver's tracking-noise estimate) leave out multipath and the
residual errors of the satellite clock, orbit and atmosphere models, so they are too small by an unknown
common factor k. A weighted least-squares position does not depend on k, but a robust loss does: its scale
(Huber 1.345, Cauchy 2.3849 for 95 % efficiency) is in units of the residuals' true standard deviation.
``estimate_scale`` estimates k per epoch as the M-estimators of location and scale do (Huber, Robust
Statistics, 1981, ch. 6): k = max(1, 1.4826 median |r_i / sigma_i| sqrt(M / (M - 4))), the normalized median
absolute whitened residual (consistent for Gaussian noise, robust to up to half the pseudoranges being
outliers) corrected for the 4 unknowns, alternated with the fit at sigmas k sigma_i until k settles. It is
never below 1: the reported uncertainty is a floor of the pseudorange error, not an overestimate.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..errors import GeometryError
from .fix import Fix, check_beacons, initial_guess, sigmas, weighted_fix

__all__ = [
    "C_LIGHT",
    "OMEGA_EARTH",
    "fit_scaled",
    "multilaterate",
    "pseudorange_jacobian",
    "residual_scale",
    "sagnac_rotated",
]

OMEGA_EARTH = 7.2921151467e-5  # WGS-84 Earth rotation rate [rad/s]
C_LIGHT = 299792458.0  # [m/s]
_MAD_TO_SIGMA = 1.482602218505602  # 1 / Phi^-1(3/4): the median absolute deviation of N(0, 1) is 1 / this
_SCALE_ITERATIONS = 20


def multilaterate(
    satellites,
    pseudoranges,
    sigma=1.0,
    *,
    x0=None,
    earth_rotation: bool = False,
    loss: str | None = None,
    loss_scale: float | None = None,
    estimate_scale: bool = False,
    tol: float = 1e-12,
    max_iter: int = 50,
) -> Fix:
    """``[x, y, z, c b]`` [m] from ``pseudoranges`` ``(M,)`` [m] to ``satellites`` ``(M, 3)`` ECEF, M >= 4.

    ``sigma`` (scalar or ``(M,)``) the pseudorange noise [m] (weights 1 / sigma^2); ``x0`` ``(4,)`` the
    initial guess (default the Earth's centre with zero bias, from which Gauss-Newton converges for GNSS).
    ``earth_rotation`` rotates each satellite about the z axis by omega_E tau (tau = range / c, the Sagnac
    correction) for satellite positions given in the ECEF frame of the transmission time. ``loss`` and
    ``loss_scale`` as in ``locmap.estimation.least_squares.solve``; with ``estimate_scale`` the sigmas are
    multiplied by the factor k estimated from the residuals (module docstring), and ``Fix.sigma_scale`` is k.
    """
    s, rho = check_beacons(satellites, pseudoranges, "pseudoranges", dims=(3,))
    if len(s) < 4:
        raise GeometryError(f"multilateration with a clock bias needs at least 4 satellites, got {len(s)}")
    sig = sigmas(sigma, len(rho))
    x0 = initial_guess(x0, 4, lambda: np.zeros(4))

    def residual(x):
        return rho - (np.linalg.norm(sagnac_rotated(s, x, earth_rotation) - x[:3], axis=1) + x[3])

    def jacobian(x):
        return pseudorange_jacobian(x, sagnac_rotated(s, x, earth_rotation))

    def fit(k, start):
        return weighted_fix(
            residual, jacobian, start, k * sig, loss=loss, loss_scale=loss_scale, tol=tol, max_iter=max_iter
        )

    if not estimate_scale:
        return fit(1.0, x0)
    return fit_scaled(lambda k, start: fit(k, x0 if start is None else start), sig, 4)


def fit_scaled(fit, sigma, n_params: int) -> Fix:
    """The Fix of ``fit(k, start)`` (a fit at sigmas k ``sigma`` from ``start``, None the first time) with k
    estimated from its residuals by ``residual_scale``, alternated with the fit until k settles (module
    docstring); ``Fix.sigma_scale`` is k."""
    fix, k = fit(1.0, None), 1.0
    for _ in range(_SCALE_ITERATIONS):
        k_new = residual_scale(fix.residuals / sigma, n_params)
        if abs(k_new - k) <= 1e-6 * k:
            break
        k = k_new
        fix = fit(k, fix.x)
    return replace(fix, sigma_scale=k)


def residual_scale(e, n_params: int) -> float:
    """The factor k >= 1 by which whitened residuals ``e`` ``(M,)`` of a fit of ``n_params`` unknowns
    exceed unit variance: 1.4826 median |e| sqrt(M / (M - n_params)); 1 without redundancy."""
    e = np.asarray(e, dtype=float)
    m = e.shape[0]
    if m <= n_params:
        return 1.0
    return max(1.0, _MAD_TO_SIGMA * float(np.median(np.abs(e))) * np.sqrt(m / (m - n_params)))


def pseudorange_jacobian(x, satellites) -> np.ndarray:
    """d rho / d[x, y, z, c b] ``(M, 4)``: the unit vectors from each satellite to the receiver, and ones."""
    d = x[:3] - satellites
    dist = np.linalg.norm(d, axis=1)
    if np.any(dist == 0.0):
        raise GeometryError("the receiver coincides with a satellite")
    return np.column_stack([d / dist[:, None], np.ones(len(d))])


def sagnac_rotated(s, x, earth_rotation: bool = True) -> np.ndarray:
    """Satellites ``s`` ``(M, 3)`` [m ECEF at transmission] in the frame of reception at receiver state
    ``x`` (position first): rotated about z by omega_E tau, tau = |s - p| / c; ``s`` itself without
    ``earth_rotation``."""
    if not earth_rotation:
        return s
    angle = OMEGA_EARTH * np.linalg.norm(s - x[:3], axis=1) / C_LIGHT
    c, sn = np.cos(angle), np.sin(angle)
    return np.column_stack([c * s[:, 0] + sn * s[:, 1], -sn * s[:, 0] + c * s[:, 1], s[:, 2]])
