"""GPS satellite positions and clocks from broadcast ephemerides (IS-GPS-200, 20.3.3.3 and table 20-IV).

Times ``t`` are GPS seconds (since 1980-01-06); an ephemeris's ``toe`` and ``week`` give its reference time
week * 604800 + toe. The orbit: A = sqrt_a^2, n = sqrt(mu / A^3) + delta_n, M = m0 + n t_k, Kepler's
M = E - e sin E, true anomaly nu = atan2(sqrt(1 - e^2) sin E, cos E - e), argument of latitude
Phi = nu + omega with the second-harmonic corrections (cus, cuc; crs, crc; cis, cic), the node
Omega = omega0 + (omega_dot - Omega_E) t_k - Omega_E toe, and the ECEF position of the rotated orbital plane.
The clock (20.3.3.3.3.1): dt_sv = af0 + af1 (t - toc) + af2 (t - toc)^2 + F e sqrt_a sin E with
F = -2 sqrt(mu) / c^2, the relativistic term; the L1 C/A code adds the group delay: dt_L1 = dt_sv - TGD,
dt_L2 = dt_sv - (f1/f2)^2 TGD, and the L1/L2 ionosphere-free combination needs no TGD (20.3.3.3.3.2).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields

import numpy as np

from .._checks import as_vector
from ..errors import InputError

__all__ = [
    "C_LIGHT",
    "DEFAULT_MAX_AGE",
    "Ephemerides",
    "F_REL",
    "GAMMA_L2",
    "MU_GPS",
    "OMEGA_E_GPS",
    "SECONDS_PER_WEEK",
    "SatelliteStates",
    "eccentric_anomaly",
    "satellite_clock",
    "satellite_position",
    "transmit_states",
]

MU_GPS = 3.986005e14  # IS-GPS-200 Earth gravitational constant [m^3/s^2]
OMEGA_E_GPS = 7.2921151467e-5  # IS-GPS-200 Earth rotation rate [rad/s]
C_LIGHT = 299792458.0  # [m/s]
F_REL = -2.0 * np.sqrt(MU_GPS) / C_LIGHT**2  # -4.442807633e-10 s/m^(1/2)
F_L1, F_L2 = 1575.42e6, 1227.60e6  # [Hz]
GAMMA_L2 = (F_L1 / F_L2) ** 2  # (77/60)^2
SECONDS_PER_WEEK = 604800.0
DEFAULT_MAX_AGE = 7200.0  # a broadcast ephemeris is fitted for 4 h about toe
_KEPLER_ITERATIONS = 10  # Newton steps: quadratic convergence for e < 0.03 reaches 1e-15 rad in 3


@dataclass(frozen=True)
class Ephemerides:
    """GPS broadcast ephemerides, one entry per record ``(R,)`` (the fields of a RINEX navigation record,
    ``locmap.data.formats.rinex.NAV_FIELDS``: seconds, metres, radians and radians per second; ``accuracy``
    the user range accuracy [m])."""

    prn: np.ndarray
    toc: np.ndarray
    af0: np.ndarray
    af1: np.ndarray
    af2: np.ndarray
    crs: np.ndarray
    delta_n: np.ndarray
    m0: np.ndarray
    cuc: np.ndarray
    e: np.ndarray
    cus: np.ndarray
    sqrt_a: np.ndarray
    toe: np.ndarray
    cic: np.ndarray
    omega0: np.ndarray
    cis: np.ndarray
    i0: np.ndarray
    crc: np.ndarray
    omega: np.ndarray
    omega_dot: np.ndarray
    idot: np.ndarray
    week: np.ndarray
    health: np.ndarray
    tgd: np.ndarray
    accuracy: np.ndarray

    @classmethod
    def from_records(cls, records: Mapping[str, np.ndarray]) -> Ephemerides:
        """The ephemerides from a mapping of field name to ``(R,)`` arrays (extra names are ignored)."""
        names = [f.name for f in fields(cls)]
        missing = [n for n in names if n not in records]
        if missing:
            raise InputError(f"ephemeris records lack {', '.join(missing)}")
        r = len(np.asarray(records["prn"]))
        values = {n: as_vector(records[n], n, r) for n in names}
        values["prn"] = values["prn"].astype(np.int64)
        return cls(**values)

    @property
    def t_oe(self) -> np.ndarray:
        """The reference times of ephemeris ``(R,)`` [GPS s]."""
        return self.week * SECONDS_PER_WEEK + self.toe

    def select(self, prn, t, max_age: float = DEFAULT_MAX_AGE) -> np.ndarray:
        """For each satellite ``prn`` ``(M,)`` at GPS time ``t`` (scalar or ``(M,)``), the index of its
        healthy ephemeris with the nearest reference time within ``max_age`` seconds, or -1."""
        prn = np.asarray(prn, dtype=np.int64)
        t = np.broadcast_to(np.asarray(t, dtype=float), prn.shape)
        age = np.abs(t[:, None] - self.t_oe[None, :])
        ok = (self.prn[None, :] == prn[:, None]) & (self.health[None, :] == 0) & (age <= max_age)
        age = np.where(ok, age, np.inf)
        best = np.argmin(age, axis=1) if len(self.prn) else np.zeros(len(prn), dtype=np.int64)
        return np.where(np.any(ok, axis=1), best, -1)


@dataclass(frozen=True)
class SatelliteStates:
    """Satellites at their transmission times: ``t_tx`` ``(M,)`` [GPS s], ``xyz`` ``(M, 3)`` [m] in the ECEF
    frame of the transmission time, ``clock`` ``(M,)`` [s] the satellite clock offset including the
    relativistic term and, per the signal, the group delay (GPS time = satellite time - clock), ``valid``
    ``(M,)`` whether an ephemeris was found (the other rows are NaN), ``index`` ``(M,)`` which (-1: none)."""

    t_tx: np.ndarray
    xyz: np.ndarray
    clock: np.ndarray
    valid: np.ndarray
    index: np.ndarray


def satellite_position(eph: Ephemerides, index, t) -> tuple[np.ndarray, np.ndarray]:
    """ECEF positions ``(M, 3)`` [m] at GPS times ``t`` ``(M,)`` of ephemerides ``index`` ``(M,)``, and their
    eccentric anomalies E ``(M,)`` [rad] (for the relativistic clock term). Table 20-IV."""
    i = np.asarray(index, dtype=np.int64)
    tk = np.asarray(t, dtype=float) - eph.t_oe[i]
    a = eph.sqrt_a[i] ** 2
    n = np.sqrt(MU_GPS / a**3) + eph.delta_n[i]
    m = eph.m0[i] + n * tk
    e = eph.e[i]
    E = eccentric_anomaly(m, e)
    nu = np.arctan2(np.sqrt(1.0 - e * e) * np.sin(E), np.cos(E) - e)
    phi = nu + eph.omega[i]
    s2, c2 = np.sin(2.0 * phi), np.cos(2.0 * phi)
    u = phi + eph.cus[i] * s2 + eph.cuc[i] * c2
    r = a * (1.0 - e * np.cos(E)) + eph.crs[i] * s2 + eph.crc[i] * c2
    inc = eph.i0[i] + eph.cis[i] * s2 + eph.cic[i] * c2 + eph.idot[i] * tk
    xp, yp = r * np.cos(u), r * np.sin(u)
    node = eph.omega0[i] + (eph.omega_dot[i] - OMEGA_E_GPS) * tk - OMEGA_E_GPS * eph.toe[i]
    cn, sn, ci = np.cos(node), np.sin(node), np.cos(inc)
    xyz = np.column_stack([xp * cn - yp * ci * sn, xp * sn + yp * ci * cn, yp * np.sin(inc)])
    return xyz, E


def eccentric_anomaly(mean_anomaly, e) -> np.ndarray:
    """E solving Kepler's equation M = E - e sin E by Newton's method (vectorized) [rad]."""
    m = np.asarray(mean_anomaly, dtype=float)
    E = m.copy()
    for _ in range(_KEPLER_ITERATIONS):
        step = (E - e * np.sin(E) - m) / (1.0 - e * np.cos(E))
        E = E - step
        if np.all(np.abs(step) < 1e-14):
            break
    return E


def satellite_clock(eph: Ephemerides, index, t, E, group_delay: float = 1.0) -> np.ndarray:
    """Satellite clock offsets ``(M,)`` [s] at GPS times ``t``: the polynomial, the relativistic term
    F e sqrt_a sin E, less ``group_delay`` times TGD (1 for L1 C/A, GAMMA_L2 for L2 P, 0 for the L1/L2
    ionosphere-free combination). 20.3.3.3.3.1-2."""
    i = np.asarray(index, dtype=np.int64)
    dt = np.asarray(t, dtype=float) - eph.toc[i]
    poly = eph.af0[i] + eph.af1[i] * dt + eph.af2[i] * dt * dt
    return poly + F_REL * eph.e[i] * eph.sqrt_a[i] * np.sin(E) - group_delay * eph.tgd[i]


def transmit_states(
    eph: Ephemerides,
    prn,
    t_rx: float,
    pseudorange,
    group_delay: float = 1.0,
    max_age: float = DEFAULT_MAX_AGE,
) -> SatelliteStates:
    """The satellites ``prn`` ``(M,)`` at the transmission of signals received at receiver time ``t_rx``
    [GPS s on the receiver's clock] with ``pseudorange`` ``(M,)`` [m].

    The pseudorange is c (t_rx - t_sv), so the transmission on the satellite's clock is t_sv = t_rx - P / c
    whatever the receiver's clock error, and in GPS time t_tx = t_sv - dt_sv(t_tx), one fixed-point step
    t_tx = t_sv - dt_sv(t_sv) (over |dt_sv| < 1 ms the clock changes by under 1e-14 s, af1 and the
    relativistic term's rate being below 1e-11). The position is in the ECEF frame of t_tx; the
    Earth's rotation during the signal's travel (Sagnac) is left to the solver, which knows the receiver.
    """
    prn = np.asarray(prn, dtype=np.int64)
    rho = as_vector(pseudorange, "pseudorange", len(prn))
    t_sv = t_rx - rho / C_LIGHT
    idx = eph.select(prn, t_sv, max_age)
    valid = idx >= 0
    i = np.where(valid, idx, 0)
    t_tx = t_sv
    if len(eph.prn):
        _, E = satellite_position(eph, i, t_sv)
        t_tx = t_sv - satellite_clock(eph, i, t_sv, E, group_delay)
        xyz, E = satellite_position(eph, i, t_tx)
        clock = satellite_clock(eph, i, t_tx, E, group_delay)
    else:
        xyz, clock = np.zeros((len(prn), 3)), np.zeros(len(prn))
    xyz = np.where(valid[:, None], xyz, np.nan)
    return SatelliteStates(np.where(valid, t_tx, np.nan), xyz, np.where(valid, clock, np.nan), valid, idx)
