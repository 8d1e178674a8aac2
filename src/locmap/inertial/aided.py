"""Running the GNSS-aided INS over logged arrays: IMU samples, GNSS fixes, and the vehicle constraints.

Each aiding event is applied at the last IMU stamp at or before its time (the IMU's 5 ms grid): GNSS fixes
first, then the non-holonomic constraint at ``nhc_rate`` and zero-velocity updates where ``still`` marks the
IMU samples at rest.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._checks import as_matrix, as_vector
from ..errors import InputError
from .ekf import GnssIns, Track

__all__ = ["AidedRun", "run_aided"]


@dataclass(frozen=True)
class AidedRun:
    """``track`` (filtered, at the covariance epochs), ``smoothed`` (RTS, or None), and per GNSS fix its
    time ``gnss_t`` (M,), ``gnss_nis`` (M,) and whether the gate ``accepted`` it (M,); update counts."""

    track: Track
    smoothed: Track | None
    gnss_t: np.ndarray
    gnss_nis: np.ndarray
    accepted: np.ndarray
    nhc_updates: int
    zupt_updates: int


def run_aided(
    filt: GnssIns,
    t,
    gyro,
    accel,
    gnss_t,
    gnss_p,
    gnss_cov,
    lever=(0.0, 0.0, 0.0),
    gate: float | None = 0.9999,
    nhc_std: float | None = None,
    nhc_rate: float = 10.0,
    R_body_vehicle=None,
    nhc_rows=(1, 2),
    still=None,
    zupt_std: float = 0.02,
    smooth: bool = False,
) -> AidedRun:
    """Run ``filt`` (built with ``record=True``) over IMU samples ``t`` (N,), ``gyro``, ``accel`` (N, 3) and
    GNSS antenna fixes ``gnss_p`` (M, 3) [m ENU] at ``gnss_t`` (M,) with covariances ``gnss_cov`` (M, 3, 3)
    or (3, 3). ``nhc_std`` [m/s] switches the non-holonomic constraint on, on the vehicle-frame velocity
    components ``nhc_rows`` (1 lateral, 2 vertical); ``still`` (N,) bool the zero-velocity updates."""
    t = as_vector(t, "t")
    gyro = as_matrix(gyro, "gyro", (t.shape[0], 3))
    accel = as_matrix(accel, "accel", (t.shape[0], 3))
    gnss_t = as_vector(gnss_t, "gnss_t")
    gnss_p = as_matrix(gnss_p, "gnss_p", (gnss_t.shape[0], 3))
    cov = np.asarray(gnss_cov, dtype=float)
    cov = np.broadcast_to(cov, (gnss_t.shape[0], 3, 3)) if cov.shape == (3, 3) else cov
    if cov.shape != (gnss_t.shape[0], 3, 3):
        raise InputError(f"gnss_cov must be (3, 3) or ({gnss_t.shape[0]}, 3, 3), got {cov.shape}")
    still = np.zeros(t.shape[0], bool) if still is None else np.asarray(still, dtype=bool)
    if still.shape != t.shape:
        raise InputError(f"still must have shape {t.shape}, got {still.shape}")
    keep = t > filt.t
    t, gyro, accel, still = t[keep], gyro[keep], accel[keep], still[keep]
    # aiding events on the IMU grid: index of the last sample at or before each event
    fix_at = np.searchsorted(t, gnss_t, side="right") - 1
    con_t = np.arange(t[0], t[-1], 1.0 / nhc_rate) if (nhc_std is not None or still.any()) else np.empty(0)
    con_at = np.unique(np.searchsorted(t, con_t, side="right") - 1)
    stops = np.unique(np.concatenate([fix_at[fix_at >= 0], con_at[con_at >= 0], [t.shape[0] - 1]]))
    nis = np.full(gnss_t.shape[0], np.nan)
    accepted = np.zeros(gnss_t.shape[0], bool)
    con_set = set(con_at.tolist())
    fixes_by_stop = {}
    for j, k in enumerate(fix_at):
        if k >= 0:
            fixes_by_stop.setdefault(int(k), []).append(j)
    n_nhc = n_zupt = 0
    start = 0
    for k in stops:
        filt.predict(t[start : k + 1], gyro[start : k + 1], accel[start : k + 1])
        start = k + 1
        for j in fixes_by_stop.get(int(k), ()):
            info = filt.update_position(gnss_p[j], cov[j], lever, gate)
            nis[j], accepted[j] = info.nis, info.accepted
        if k in con_set:
            if still[k]:
                filt.update_zupt(zupt_std)
                n_zupt += 1
            elif nhc_std is not None:
                filt.update_nhc(nhc_std, R_body_vehicle, nhc_rows)
                n_nhc += 1
    return AidedRun(filt.track(), filt.smooth() if smooth else None, gnss_t, nis, accepted, n_nhc, n_zupt)
