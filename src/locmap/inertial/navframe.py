"""The navigation frame: a fixed ENU tangent frame at a geodetic origin, with WGS-84 normal gravity.

locmap's inertial navigation runs in one frame, ``n``: east-north-up axes tangent to the WGS-84 ellipsoid at
an origin (lat0, lon0, h0), fixed to the Earth. Positions are ENU coordinates [m] about the origin, velocities
are relative to the Earth, expressed in ENU [m/s], and headings are against true north. The frame rotates with
the Earth at omega_ie^n = Omega [0, cos lat0, sin lat0]; being Earth-fixed it has no transport rate, and over
a vehicle's working area (kilometres) it stays the tangent frame of the local vertical to within d / R_E rad.

Gravity is normal gravity (gravitation plus centrifugal), Somigliana's formula with the second-order height
correction (NIMA TR8350.2, eqs. 4-1 and 4-3), along the ellipsoid normal at the point, rotated into ``n``:
g^n(p) = -gamma(lat, h) R_enu0_ecef R_enu_ecef(lat, lon)^T e_up.

Conversions: ``to_geodetic`` / ``from_geodetic`` go through ECEF (``locmap.geometry.wgs84``); NED
coordinates of the same origin are ``ENU_TO_NED @ p`` (swap east and north, negate up), and the same matrix
maps NED back to ENU (it is its own inverse).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from ..geometry import wgs84
from ..geometry._arrays import last_axis

__all__ = ["NavFrame", "normal_gravity"]

GAMMA_E = 9.7803253359  # normal gravity at the equator [m/s^2]
SOMIGLIANA_K = 0.00193185265241  # (b gamma_p) / (a gamma_e) - 1
GRAVITY_M = wgs84.OMEGA_E**2 * wgs84.A**2 * wgs84.B / wgs84.GM  # omega^2 a^2 b / GM
ENU_TO_NED = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])


def normal_gravity(lat, h):
    """WGS-84 normal gravity gamma(lat, h) [m/s^2] at geodetic latitude ``lat`` [rad] and height ``h`` [m].

    gamma_0 = gamma_e (1 + k sin^2 lat) / sqrt(1 - e^2 sin^2 lat) (Somigliana), and
    gamma = gamma_0 [1 - 2 (1 + f + m - 2 f sin^2 lat) h / a + 3 h^2 / a^2].
    """
    s2 = np.sin(np.asarray(lat, dtype=float)) ** 2
    h = np.asarray(h, dtype=float)
    g0 = GAMMA_E * (1.0 + SOMIGLIANA_K * s2) / np.sqrt(1.0 - wgs84.E2 * s2)
    f = wgs84.F
    return g0 * (1.0 - 2.0 * (1.0 + f + GRAVITY_M - 2.0 * f * s2) * h / wgs84.A + 3.0 * h**2 / wgs84.A**2)


@dataclass(frozen=True)
class NavFrame:
    """The ENU navigation frame at ``origin`` = (lat [rad], lon [rad], h [m]) (module docstring).

    ``earth_rate`` False drops the Earth's rotation from the mechanization (omega_ie^n = 0), as a consumer IMU
    cannot sense it anyway; gravity still holds its centrifugal part.
    """

    lat: float
    lon: float
    h: float
    earth_rate: bool = True
    _R: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        for name in ("lat", "lon", "h"):
            v = getattr(self, name)
            if not np.isfinite(v):
                raise InputError(f"NavFrame {name} must be finite, got {v}")
            object.__setattr__(self, name, float(v))
        if abs(self.lat) > np.pi / 2:
            raise InputError(f"NavFrame lat must lie in [-pi/2, pi/2] rad, got {self.lat}")
        object.__setattr__(self, "_R", wgs84.R_enu_ecef(self.lat, self.lon))

    @property
    def omega_ie(self) -> np.ndarray:
        """The Earth's rotation rate in ENU, Omega [0, cos lat0, sin lat0] [rad/s]; 0 without Earth rate."""
        if not self.earth_rate:
            return np.zeros(3)
        return wgs84.OMEGA_E * np.array([0.0, np.cos(self.lat), np.sin(self.lat)])

    def to_geodetic(self, p):
        """(lat, lon, h) [rad, rad, m] of ENU positions ``(..., 3)``."""
        return wgs84.ecef_to_geodetic(wgs84.enu_to_ecef(last_axis(p, "p", 3), self.lat, self.lon, self.h))

    def from_geodetic(self, lat, lon, h):
        """ENU positions ``(..., 3)`` [m] of geodetic coordinates."""
        return wgs84.ecef_to_enu(wgs84.geodetic_to_ecef(lat, lon, h), self.lat, self.lon, self.h)

    def gravity(self, p):
        """Normal gravity vectors g^n ``(..., 3)`` [m/s^2] at ENU positions ``p`` ``(..., 3)``."""
        lat, lon, h = self.to_geodetic(p)
        up_ecef = wgs84.R_enu_ecef(lat, lon)[..., 2, :]
        return -normal_gravity(lat, h)[..., None] * np.einsum("ij,...j->...i", self._R, up_ecef)

    def gravity_expansion(self, p):
        """(g^n(p) (3,), its gradient dg/dp (3, 3) by central differences over +-10 m, p (3,)): the
        first-order expansion the mechanization evaluates gravity from near ``p``."""
        p = np.asarray(p, dtype=float).reshape(3)
        step = 10.0
        probes = p + step * np.concatenate([np.eye(3), -np.eye(3), np.zeros((1, 3))])
        g = self.gravity(probes)
        return g[6], (g[:3] - g[3:6]).T / (2.0 * step), p.copy()
