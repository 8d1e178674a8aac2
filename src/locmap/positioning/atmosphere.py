"""Signal delays of the atmosphere for single-frequency GNSS: Klobuchar ionosphere, Saastamoinen troposphere.

Angles in radians, heights in metres above the ellipsoid, delays in metres (positive: the signal is late).
"""

from __future__ import annotations

import numpy as np

__all__ = ["C_LIGHT", "klobuchar", "saastamoinen_zenith", "tropo_mapping", "troposphere"]

C_LIGHT = 299792458.0  # [m/s]
_SEMI = np.pi  # radians per semicircle


def klobuchar(lat, lon, azimuth, elevation, tow, alpha, beta) -> np.ndarray:
    """The GPS L1 ionospheric delay [m] of the broadcast model (IS-GPS-200, 20.3.3.5.2.5, figure 20-4).

    Receiver geodetic ``lat``, ``lon``, satellite ``azimuth`` and ``elevation`` [rad] (arrays broadcast),
    ``tow`` the GPS time of week [s], ``alpha`` and ``beta`` ``(4,)`` the navigation message's coefficients.
    In semicircles: psi = 0.0137 / (E + 0.11) - 0.022 the Earth angle to the pierce point, its latitude
    phi_i = phi_u + psi cos A (within +-0.416), longitude lambda_i = lambda_u + psi sin A / cos phi_i,
    geomagnetic latitude phi_m = phi_i + 0.064 cos(lambda_i - 1.617), local time t = 43200 lambda_i + tow
    (mod 86400), slant factor F = 1 + 16 (0.53 - E)^3; with AMP = sum alpha_n phi_m^n (>= 0),
    PER = sum beta_n phi_m^n (>= 72000 s) and x = 2 pi (t - 50400) / PER the delay is
    F (5e-9 + AMP (1 - x^2 / 2 + x^4 / 24)) s for |x| < 1.57, else F 5e-9 s.
    """
    el = np.asarray(elevation, dtype=float) / _SEMI
    az = np.asarray(azimuth, dtype=float)
    psi = 0.0137 / (el + 0.11) - 0.022
    phi_i = np.clip(lat / _SEMI + psi * np.cos(az), -0.416, 0.416)
    lam_i = lon / _SEMI + psi * np.sin(az) / np.cos(phi_i * _SEMI)
    phi_m = phi_i + 0.064 * np.cos((lam_i - 1.617) * _SEMI)
    t = np.mod(43200.0 * lam_i + tow, 86400.0)
    f = 1.0 + 16.0 * (0.53 - el) ** 3
    powers = phi_m[..., None] ** np.arange(4)
    amp = np.maximum(powers @ np.asarray(alpha, dtype=float), 0.0)
    per = np.maximum(powers @ np.asarray(beta, dtype=float), 72000.0)
    x = 2.0 * np.pi * (t - 50400.0) / per
    night = 5e-9
    delay = np.where(np.abs(x) < 1.57, night + amp * (1.0 - x**2 / 2.0 + x**4 / 24.0), night)
    return C_LIGHT * f * delay


def saastamoinen_zenith(lat, h, humidity: float = 0.7) -> tuple[np.ndarray, np.ndarray]:
    """Zenith hydrostatic and wet delays [m] (Saastamoinen 1972, in Davis et al. 1985's form) in a standard
    atmosphere at height ``h``: pressure P = 1013.25 (1 - 2.2557e-5 h)^5.2568 hPa, temperature
    T = 288.15 - 0.0065 h K, water vapour pressure e = humidity 6.108 exp((17.15 T - 4684) / (T - 38.45)) hPa.
    ZHD = 0.0022768 P / (1 - 0.00266 cos 2 lat - 0.28e-6 h), ZWD = 0.002277 (1255 / T + 0.05) e."""
    h = np.clip(np.asarray(h, dtype=float), -500.0, 1e4)
    p = 1013.25 * (1.0 - 2.2557e-5 * h) ** 5.2568
    temp = 288.15 - 0.0065 * h
    e = humidity * 6.108 * np.exp((17.15 * temp - 4684.0) / (temp - 38.45))
    zhd = 0.0022768 * p / (1.0 - 0.00266 * np.cos(2.0 * lat) - 0.28e-6 * h)
    zwd = 0.002277 * (1255.0 / temp + 0.05) * e
    return zhd, zwd


def tropo_mapping(elevation) -> np.ndarray:
    """The troposphere's slant factor m(E) = 1.001 / sqrt(0.002001 + sin^2 E) (Black and Eisner 1984, as in
    RTCA DO-229, A.4.2.4); 1 at the zenith, about 10 at 5 degrees."""
    return 1.001 / np.sqrt(0.002001 + np.sin(np.asarray(elevation, dtype=float)) ** 2)


def troposphere(lat, h, elevation, humidity: float = 0.7) -> np.ndarray:
    """Slant tropospheric delay [m]: (ZHD + ZWD) m(E) of ``saastamoinen_zenith`` and ``tropo_mapping``."""
    zhd, zwd = saastamoinen_zenith(lat, h, humidity)
    return (zhd + zwd) * tropo_mapping(elevation)
