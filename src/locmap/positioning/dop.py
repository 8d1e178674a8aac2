"""Dilution of precision: how satellite geometry scales pseudorange noise into position and clock error."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._checks import as_points, as_vector
from ..errors import GeometryError, InputError
from ..geometry.wgs84 import R_enu_ecef, ecef_to_geodetic

__all__ = ["DOP", "dop", "dop_from_geometry"]


@dataclass(frozen=True)
class DOP:
    """Dilution of precision: geometric, position, horizontal, vertical and time (unitless)."""

    gdop: float
    pdop: float
    hdop: float
    vdop: float
    tdop: float


def dop(satellites, receiver) -> DOP:
    """The DOPs of ``satellites`` ``(M, 3)`` ECEF [m] seen from ``receiver`` ``(3,)`` ECEF [m], M >= 4.

    G has rows [-e_i^T, 1] with e_i the ENU unit vector from the receiver to satellite i; with
    Q = (G^T G)^-1: GDOP = sqrt(tr Q), PDOP = sqrt(Q_EE + Q_NN + Q_UU), HDOP = sqrt(Q_EE + Q_NN),
    VDOP = sqrt(Q_UU), TDOP = sqrt(Q_tt). GeometryError when G has rank below 4.
    """
    s = as_points(satellites, "satellites", 3)
    p = as_vector(receiver, "receiver", 3)
    if len(s) < 4:
        raise GeometryError(f"DOP needs at least 4 satellites, got {len(s)}")
    los = s - p
    dist = np.linalg.norm(los, axis=1)
    if np.any(dist == 0.0):
        raise InputError("receiver coincides with a satellite")
    if np.linalg.norm(p) > 1e3:
        lat, lon, _ = ecef_to_geodetic(p)
        e = (R_enu_ecef(lat, lon) @ (los / dist[:, None]).T).T
    else:
        e = los / dist[:, None]  # at the Earth's centre no local frame exists: stay in ECEF axes
    return dop_from_geometry(np.column_stack([-e, np.ones(len(e))]))


def dop_from_geometry(G) -> DOP:
    """The DOPs of a geometry matrix ``G`` ``(M, 4)`` with rows [-e_E, -e_N, -e_U, 1] (local ENU)."""
    G = np.asarray(G, dtype=float)
    if G.ndim != 2 or G.shape[1] != 4:
        raise InputError(f"G must have shape (M, 4), got {G.shape}")
    sv = np.linalg.svd(G, compute_uv=False)
    if len(sv) < 4 or sv[-1] <= 1e-10 * sv[0]:
        raise GeometryError("the satellite geometry is degenerate: G has rank below 4")
    q = np.diag(np.linalg.inv(G.T @ G))
    return DOP(
        gdop=float(np.sqrt(q.sum())),
        pdop=float(np.sqrt(q[:3].sum())),
        hdop=float(np.sqrt(q[0] + q[1])),
        vdop=float(np.sqrt(q[2])),
        tdop=float(np.sqrt(q[3])),
    )
