"""The WGS-84 ellipsoid: geodetic <-> ECEF coordinates and local ENU / NED frames.

Geodetic latitude ``lat`` and longitude ``lon`` are in radians, ellipsoidal height ``h`` in metres; ECEF
coordinates ``xyz`` ``(..., 3)`` in metres. ENU is east-north-up and NED north-east-down, both tangent to the
ellipsoid at a reference point. Every function is vectorized with numpy broadcasting.
"""

from __future__ import annotations

import numpy as np

from ._arrays import batch_shape, last_axis, scalars

__all__ = [
    "A",
    "B",
    "E2",
    "EP2",
    "F",
    "GM",
    "OMEGA_E",
    "R_enu_ecef",
    "R_ned_ecef",
    "ecef_to_enu",
    "ecef_to_geodetic",
    "ecef_to_ned",
    "enu_to_ecef",
    "geodetic_to_ecef",
    "ned_to_ecef",
    "radii_of_curvature",
]

A = 6378137.0  # semi-major axis [m]
F = 1.0 / 298.257223563  # flattening
B = A * (1.0 - F)  # semi-minor axis [m]
E2 = F * (2.0 - F)  # first eccentricity squared
EP2 = E2 / (1.0 - E2)  # second eccentricity squared
OMEGA_E = 7.292115e-5  # Earth's rotation rate [rad/s]
GM = 3.986004418e14  # Earth's gravitational constant [m^3/s^2]

# Fixed-point refinements of Bowring's latitude; each shrinks its error by a factor of about e^2.
_REFINEMENTS = 2


def radii_of_curvature(lat):
    """(M, N) [m]: meridian and prime-vertical radii of curvature at geodetic latitudes ``lat``."""
    s2 = np.sin(scalars(lat, "lat")) ** 2
    w = np.sqrt(1.0 - E2 * s2)
    return A * (1.0 - E2) / w**3, A / w


def geodetic_to_ecef(lat, lon, h):
    """ECEF positions ``(..., 3)`` [m] of geodetic ``lat``, ``lon`` [rad] and height ``h`` [m].

    x = (N + h) cos lat cos lon, y = (N + h) cos lat sin lon, z = (N (1 - e^2) + h) sin lat.
    """
    lat, lon, h = scalars(lat, "lat"), scalars(lon, "lon"), scalars(h, "h")
    batch_shape("geodetic_to_ecef", lat.shape, lon.shape, h.shape)
    _, n = radii_of_curvature(lat)
    cl = np.cos(lat)
    return np.stack(
        [(n + h) * cl * np.cos(lon), (n + h) * cl * np.sin(lon), (n * (1.0 - E2) + h) * np.sin(lat)], axis=-1
    )


def ecef_to_geodetic(xyz):
    """(lat, lon, h): geodetic latitude and longitude [rad] and height [m] of ECEF positions ``(..., 3)``.

    Bowring's parametric-latitude formula starts the latitude, and fixed-point steps
    lat = atan2(z + e^2 N sin lat, p) refine it; the height h = p cos lat + z sin lat - a^2 / N holds at the
    poles too. Accurate far below a millimetre from the Earth's surface out to beyond GNSS orbits (not within
    a few hundred kilometres of the Earth's centre, where the geodetic coordinates are not unique).
    """
    xyz = last_axis(xyz, "xyz", 3)
    x, y, z = np.moveaxis(xyz, -1, 0)
    p = np.hypot(x, y)
    u = np.arctan2(z * A, p * B)
    lat = np.arctan2(z + EP2 * B * np.sin(u) ** 3, p - E2 * A * np.cos(u) ** 3)
    for _ in range(_REFINEMENTS):
        _, n = radii_of_curvature(lat)
        lat = np.arctan2(z + E2 * n * np.sin(lat), p)
    _, n = radii_of_curvature(lat)
    h = p * np.cos(lat) + z * np.sin(lat) - A * A / n
    return lat, np.arctan2(y, x), h


def R_enu_ecef(lat, lon):
    """Rotations ``(..., 3, 3)`` taking ECEF vectors to the ENU frame at ``lat``, ``lon`` [rad].

    Rows are the east, north and up unit vectors in ECEF: e = [-sin lon, cos lon, 0],
    n = [-sin lat cos lon, -sin lat sin lon, cos lat], u = [cos lat cos lon, cos lat sin lon, sin lat].
    """
    lat, lon = scalars(lat, "lat"), scalars(lon, "lon")
    batch_shape("R_enu_ecef", lat.shape, lon.shape)
    sl, cl, so, co = np.sin(lat), np.cos(lat), np.sin(lon), np.cos(lon)
    zero = np.zeros_like(sl * so)
    return np.stack(
        [
            np.stack([-so + zero, co + zero, zero], -1),
            np.stack([-sl * co, -sl * so, cl + zero], -1),
            np.stack([cl * co, cl * so, sl + zero], -1),
        ],
        axis=-2,
    )


def R_ned_ecef(lat, lon):
    """Rotations ``(..., 3, 3)`` taking ECEF vectors to the NED frame at ``lat``, ``lon`` [rad]."""
    return R_enu_ecef(lat, lon)[..., [1, 0, 2], :] * np.array([1.0, 1.0, -1.0])[:, None]


def ecef_to_enu(xyz, ref_lat, ref_lon, ref_h):
    """ENU coordinates ``(..., 3)`` [m] of ECEF positions, in the frame at the geodetic reference point."""
    return _to_local(R_enu_ecef, xyz, ref_lat, ref_lon, ref_h)


def enu_to_ecef(enu, ref_lat, ref_lon, ref_h):
    """ECEF positions ``(..., 3)`` [m] of ENU coordinates in the local frame at the reference point."""
    return _from_local(R_enu_ecef, last_axis(enu, "enu", 3), ref_lat, ref_lon, ref_h)


def ecef_to_ned(xyz, ref_lat, ref_lon, ref_h):
    """NED coordinates ``(..., 3)`` [m] of ECEF positions, in the frame at the geodetic reference point."""
    return _to_local(R_ned_ecef, xyz, ref_lat, ref_lon, ref_h)


def ned_to_ecef(ned, ref_lat, ref_lon, ref_h):
    """ECEF positions ``(..., 3)`` [m] of NED coordinates in the local frame at the reference point."""
    return _from_local(R_ned_ecef, last_axis(ned, "ned", 3), ref_lat, ref_lon, ref_h)


def _to_local(rotation, xyz, lat, lon, h):
    xyz = last_axis(xyz, "xyz", 3)
    origin = geodetic_to_ecef(lat, lon, h)
    batch_shape("reference point", xyz.shape[:-1], origin.shape[:-1])
    return np.einsum("...ij,...j->...i", rotation(lat, lon), xyz - origin)


def _from_local(rotation, local, lat, lon, h):
    origin = geodetic_to_ecef(lat, lon, h)
    batch_shape("reference point", local.shape[:-1], origin.shape[:-1])
    return np.einsum("...ji,...j->...i", rotation(lat, lon), local) + origin
