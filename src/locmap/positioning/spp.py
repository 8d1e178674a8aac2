"""Single-point positioning: one epoch of GPS code pseudoranges with broadcast ephemerides.

The measurement model of ``locmap.positioning.multilateration`` (rho = |s - p| + c b, Sagnac-corrected) on
corrected pseudoranges rho = P + c dt_sv - I - T: the satellites at transmission and their clocks from
``locmap.positioning.ephemeris.transmit_states``, the ionosphere I from the Klobuchar model (or removed by
the L1/L2 combination P_IF = (gamma P1 - P2) / (gamma - 1), gamma = (f1 / f2)^2), the troposphere T from
Saastamoinen with a mapping function (``locmap.positioning.atmosphere``). Elevations, and with them the
corrections, the mask and the weights, depend on the receiver position: the solve is repeated from the
previous fix until it moves less than 10 m, when the elevations change by under 5e-7 rad and the
corrections by under a millimetre (the first pass, from the Earth's centre, uses all satellites
uncorrected; from a previous epoch's fix one pass usually suffices).

Weights follow RTKLIB's error model (T. Takasu, RTKLIB 2.4.2 manual, E.6): variance
a^2 + b^2 / sin^2 E of the code (a = b = ``sigma``), plus the satellite's user range accuracy squared, plus
(0.5 I)^2 for the broadcast ionosphere model's residual, plus (0.3 m / (sin E + 0.1))^2 for the
troposphere's; with ``weighting="equal"`` every pseudorange gets sigma^2.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import GeometryError, InputError
from ..geometry.wgs84 import R_enu_ecef, ecef_to_geodetic
from .atmosphere import klobuchar, troposphere
from .dop import DOP, dop
from .ephemeris import C_LIGHT, GAMMA_L2, OMEGA_E_GPS, SECONDS_PER_WEEK, Ephemerides, transmit_states
from .fix import Fix
from .multilateration import multilaterate
from .raim import raim_fix

__all__ = ["IONOSPHERE", "SppFix", "WEIGHTING", "earth_rotated", "elevation_azimuth", "error_sigmas", "spp"]

IONOSPHERE = ("klobuchar", "iono-free", "none")
WEIGHTING = ("elevation", "equal")
_MAX_PASSES = 8
_SETTLED = 10.0  # [m] a fix this close to the one the corrections were computed at ends the passes
_KLOBUCHAR_RESIDUAL = 0.5  # fraction of the broadcast model's delay taken as its error (1 sigma)
_TROPO_ERROR = 0.3  # [m] at the zenith, RTKLIB's ERR_SAAS


@dataclass(frozen=True)
class SppFix:
    """One epoch's solution. ``fix.x`` = [x, y, z, c b] [m ECEF; m], ``fix`` as from ``multilaterate`` over
    the ``used`` satellites. Per satellite ``(M,)``: ``used`` (ephemeris found, pseudorange present, above the
    mask, not excluded), ``excluded`` (by RAIM), ``elevation``, ``azimuth`` [rad], ``iono`` and ``tropo``
    delays applied [m], ``sat_xyz`` ``(M, 3)`` [m ECEF at transmission], ``sat_clock`` [s], ``sigma`` [m];
    ``dop`` of the used satellites."""

    fix: Fix
    used: np.ndarray
    excluded: np.ndarray
    elevation: np.ndarray
    azimuth: np.ndarray
    iono: np.ndarray
    tropo: np.ndarray
    sat_xyz: np.ndarray
    sat_clock: np.ndarray
    sigma: np.ndarray
    dop: DOP


def spp(
    t_rx: float,
    prn,
    p1,
    eph: Ephemerides,
    *,
    p2=None,
    ion_alpha=None,
    ion_beta=None,
    ionosphere: str = "klobuchar",
    troposphere_model: bool = True,
    elevation_mask: float = np.deg2rad(10.0),
    weighting: str = "elevation",
    sigma: float = 0.3,
    sigma_scale: float = 1.0,
    raim: bool = False,
    p_fa: float = 1e-3,
    x0=None,
) -> SppFix:
    """The SPP fix at receiver time ``t_rx`` [GPS s] from L1 code pseudoranges ``p1`` ``(M,)`` [m] of GPS
    satellites ``prn`` ``(M,)`` (NaN: none), ``p2`` the L2 ones for ``ionosphere="iono-free"``; ``ion_alpha``,
    ``ion_beta`` the Klobuchar coefficients for ``"klobuchar"``; with ``raim`` and another ionosphere option,
    ``p2`` (when given) picks the satellite to exclude (``locmap.positioning.raim``). GeometryError when
    fewer than 4 satellites remain."""
    if ionosphere not in IONOSPHERE:
        raise InputError(f"ionosphere must be one of {', '.join(IONOSPHERE)}, got {ionosphere!r}")
    if weighting not in WEIGHTING:
        raise InputError(f"weighting must be one of {', '.join(WEIGHTING)}, got {weighting!r}")
    prn = np.asarray(prn, dtype=np.int64)
    p1 = np.asarray(p1, dtype=float)
    if p1.shape != prn.shape or prn.ndim != 1:
        raise InputError(f"p1 must have the shape of prn ({prn.shape}), got {p1.shape}")
    if p2 is not None:
        p2 = np.asarray(p2, dtype=float)
        if p2.shape != prn.shape:
            raise InputError(f"p2 must have the shape of prn ({prn.shape}), got {p2.shape}")
    if ionosphere == "iono-free":
        if p2 is None:
            raise InputError("ionosphere='iono-free' needs p2")
        code, group_delay, noise = (GAMMA_L2 * p1 - p2) / (GAMMA_L2 - 1.0), 0.0, np.hypot(GAMMA_L2, 1.0)
        noise /= GAMMA_L2 - 1.0
    else:
        code, group_delay, noise = p1, 1.0, 1.0
    if ionosphere == "klobuchar" and (ion_alpha is None or ion_beta is None):
        raise InputError("ionosphere='klobuchar' needs ion_alpha and ion_beta")
    present = np.isfinite(code)
    sat = transmit_states(eph, prn, t_rx, np.where(present, code, 0.0), group_delay)
    ok = present & sat.valid
    rho0 = code + C_LIGHT * sat.clock
    m = len(prn)
    el, az = np.full(m, np.pi / 2), np.zeros(m)
    iono, tropo = np.zeros(m), np.zeros(m)
    used = ok.copy()
    sig = np.full(m, sigma * noise)
    x = np.zeros(4) if x0 is None else np.asarray(x0, dtype=float)
    located = np.linalg.norm(x[:3]) > 1e6
    fix = None
    for _ in range(_MAX_PASSES):
        if located:
            lat, lon, h = ecef_to_geodetic(x[:3])
            el, az = elevation_azimuth(x[:3], earth_rotated(sat.xyz, x[:3]), lat, lon)
            used = ok & (el >= elevation_mask)
            tropo = troposphere(lat, h, el) if troposphere_model else np.zeros(m)
            if ionosphere == "klobuchar":
                iono = klobuchar(lat, lon, az, el, np.mod(t_rx, SECONDS_PER_WEEK), ion_alpha, ion_beta)
            ura = eph.accuracy[np.maximum(sat.index, 0)]
            sig = sigma_scale * error_sigmas(el, sigma * noise, ura, iono, weighting)
        if used.sum() < 4:
            raise GeometryError(f"SPP needs 4 satellites with ephemerides above the mask, got {used.sum()}")
        rho = rho0 - iono - tropo
        excluded = np.zeros(m, dtype=bool)
        if raim and located:
            check = None
            if p2 is not None and ionosphere != "iono-free":
                check = _l2_check(p2, sat, eph, iono, tropo, el, sigma, ura, weighting, sigma_scale, used)
            checked = raim_fix(sat.xyz[used], rho[used], sig[used], p_fa=p_fa, x0=x, check=check)
            fix = checked.fix
            excluded[np.flatnonzero(used)[~checked.kept]] = True
        else:
            fix = multilaterate(sat.xyz[used], rho[used], sig[used], x0=x, earth_rotation=True)
        moved = np.linalg.norm(fix.x[:3] - x[:3])
        x = fix.x
        if located and moved < _SETTLED:
            break
        located = True
    used = used & ~excluded
    return SppFix(
        fix, used, excluded, el, az, iono, tropo, sat.xyz, sat.clock, sig, dop(sat.xyz[used], x[:3])
    )


def _l2_check(p2, sat, eph, iono, tropo, el, sigma, ura, weighting, sigma_scale, used):
    """The L2 code corrected as L1's for RAIM's exclusion: the satellite clock with gamma TGD, gamma times
    the ionosphere; sigmas of the error model with that ionosphere."""
    tgd = eph.tgd[np.maximum(sat.index, 0)]
    rho2 = p2 + C_LIGHT * (sat.clock - (GAMMA_L2 - 1.0) * tgd) - GAMMA_L2 * iono - tropo
    sig2 = sigma_scale * error_sigmas(el, sigma, ura, GAMMA_L2 * iono, weighting)
    return rho2[used], sig2[used]


def earth_rotated(sat_xyz, receiver) -> np.ndarray:
    """Satellite positions ``(M, 3)`` given in the ECEF frame of their transmission, in the frame of the
    reception: rotated about z by Omega_E tau, tau = |s - p| / c (the Sagnac correction)."""
    angle = OMEGA_E_GPS * np.linalg.norm(sat_xyz - receiver, axis=1) / C_LIGHT
    c, s = np.cos(angle), np.sin(angle)
    x, y = sat_xyz[:, 0], sat_xyz[:, 1]
    return np.column_stack([c * x + s * y, -s * x + c * y, sat_xyz[:, 2]])


def elevation_azimuth(receiver, sat_xyz, lat, lon) -> tuple[np.ndarray, np.ndarray]:
    """Elevations and azimuths (clockwise from north) [rad] ``(M,)`` of satellites ``(M, 3)`` seen from
    ``receiver`` ``(3,)`` [m ECEF] at geodetic ``lat``, ``lon``."""
    los = (R_enu_ecef(lat, lon) @ (sat_xyz - receiver).T).T
    el = np.arctan2(los[:, 2], np.hypot(los[:, 0], los[:, 1]))
    return el, np.mod(np.arctan2(los[:, 0], los[:, 1]), 2.0 * np.pi)


def error_sigmas(el, code_sigma, ura, iono, weighting) -> np.ndarray:
    """Pseudorange sigmas [m] of the error model (module docstring) at elevations ``el`` [rad] (any shape),
    code sigma ``code_sigma``, user range accuracies ``ura`` and ionospheric delays ``iono`` [m]."""
    if weighting == "equal":
        return np.full(np.shape(el), code_sigma)
    s = np.sin(np.maximum(el, np.deg2rad(1.0)))
    var = code_sigma**2 * (1.0 + 1.0 / s**2) + ura**2 + (_KLOBUCHAR_RESIDUAL * iono) ** 2
    return np.sqrt(var + (_TROPO_ERROR / (s + 0.1)) ** 2)
