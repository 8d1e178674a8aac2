"""Multilateration with an unknown receiver clock bias: GNSS single-epoch positioning from pseudoranges.

The lecture's model: rho_i = |s_i - p| + c b + noise, with satellite positions s_i and the receiver position p
in ECEF [m] and the clock bias expressed in metres (c b). Weighted least squares by Gauss-Newton gives
[x, y, z, c b] and its covariance (H^T R^-1 H)^-1, H rows [-(s_i - p)^T / |s_i - p|, 1].
"""

from __future__ import annotations

import numpy as np

from ..errors import GeometryError
from .fix import Fix, check_beacons, initial_guess, sigmas, weighted_fix

OMEGA_EARTH = 7.2921151467e-5  # WGS-84 Earth rotation rate [rad/s]
C_LIGHT = 299792458.0  # [m/s]


def multilaterate(
    satellites,
    pseudoranges,
    sigma=1.0,
    *,
    x0=None,
    earth_rotation: bool = False,
    loss: str | None = None,
    loss_scale: float | None = None,
    tol: float = 1e-12,
    max_iter: int = 50,
) -> Fix:
    """``[x, y, z, c b]`` [m] from ``pseudoranges`` ``(M,)`` [m] to ``satellites`` ``(M, 3)`` ECEF, M >= 4.

    ``sigma`` (scalar or ``(M,)``) the pseudorange noise [m] (weights 1 / sigma^2); ``x0`` ``(4,)`` the
    initial guess (default the Earth's centre with zero bias, from which Gauss-Newton converges for GNSS).
    ``earth_rotation`` rotates each satellite about the z axis by omega_E tau (tau = range / c, the Sagnac
    correction) for satellite positions given in the ECEF frame of the transmission time.
    """
    s, rho = check_beacons(satellites, pseudoranges, "pseudoranges", dims=(3,))
    if len(s) < 4:
        raise GeometryError(f"multilateration with a clock bias needs at least 4 satellites, got {len(s)}")
    sig = sigmas(sigma, len(rho))
    x0 = initial_guess(x0, 4, lambda: np.zeros(4))

    def residual(x):
        return rho - (np.linalg.norm(_sat(s, x, earth_rotation) - x[:3], axis=1) + x[3])

    def jacobian(x):
        return pseudorange_jacobian(x, _sat(s, x, earth_rotation))

    return weighted_fix(
        residual, jacobian, x0, sig, loss=loss, loss_scale=loss_scale, tol=tol, max_iter=max_iter
    )


def pseudorange_jacobian(x, satellites) -> np.ndarray:
    """d rho / d[x, y, z, c b] ``(M, 4)``: the unit vectors from each satellite to the receiver, and ones."""
    d = x[:3] - satellites
    dist = np.linalg.norm(d, axis=1)
    if np.any(dist == 0.0):
        raise GeometryError("the receiver coincides with a satellite")
    return np.column_stack([d / dist[:, None], np.ones(len(d))])


def _sat(s, x, earth_rotation):
    if not earth_rotation:
        return s
    angle = OMEGA_EARTH * np.linalg.norm(s - x[:3], axis=1) / C_LIGHT
    c, sn = np.cos(angle), np.sin(angle)
    return np.column_stack([c * s[:, 0] + sn * s[:, 1], -sn * s[:, 0] + c * s[:, 1], s[:, 2]])
