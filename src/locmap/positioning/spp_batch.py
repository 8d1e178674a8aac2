"""Single-point positioning of many epochs at once: ``locmap.positioning.spp.spp``'s model, solved batched.

The same corrected pseudoranges (broadcast satellite clocks, Klobuchar ionosphere, Saastamoinen troposphere),
mask, error-model weights and Sagnac-corrected measurement model as ``spp``, for epochs ``(N,)`` by satellites
``(K,)`` arrays: the satellites at transmission for every pair in one call, then passes in which every epoch
is solved by Gauss-Newton on its own normal equations, stacked ``(N, 4, 4)``. The first pass starts at the
Earth's centre with every satellite and no corrections; each further pass computes elevations and
corrections at the previous pass's fixes, until every epoch's fix moved under 10 m (as ``spp`` ends). No
RAIM, no iono-free combination: for those, ``spp`` per epoch. Epochs with fewer than 4 usable satellites are
NaN.
"""

from __future__ import annotations

import inspect
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..geometry.wgs84 import R_enu_ecef, ecef_to_geodetic
from .atmosphere import klobuchar, troposphere
from .ephemeris import C_LIGHT, SECONDS_PER_WEEK, Ephemerides, transmit_states
from .multilateration_batch import earth_rotated_batch, gauss_newton_batch
from .spp import WEIGHTING, error_sigmas, spp

__all__ = ["BATCH_OPTIONS", "BatchFix", "spp_batch"]

BATCH_OPTIONS = (
    "ion_alpha",
    "ion_beta",
    "ionosphere",
    "troposphere_model",
    "elevation_mask",
    "weighting",
    "sigma",
)

_MAX_PASSES = 8
_SETTLED = 10.0  # [m], as spp


@dataclass(frozen=True)
class BatchFix:
    """Fixes of N epochs: ``x`` ``(N, 4)`` = [x, y, z, c b] [m ECEF; m], ``cov`` ``(N, 4, 4)``, ``used``
    ``(N, K)`` the satellites used, ``sat_xyz`` ``(N, K, 3)`` [m ECEF at transmission]; NaN rows where fewer
    than 4 satellites were usable."""

    x: np.ndarray
    cov: np.ndarray
    used: np.ndarray
    sat_xyz: np.ndarray


def spp_batch(t_rx, prn, p1, eph: Ephemerides, **options) -> BatchFix:
    """SPP fixes at receiver times ``t_rx`` ``(N,)`` [GPS s] from L1 code ``p1`` ``(N, K)`` [m] (NaN: none)
    of GPS satellites ``prn`` ``(K,)``; ``options`` are ``spp``'s keywords of the same names
    (``BATCH_OPTIONS``: ion_alpha, ion_beta, ionosphere, troposphere_model, elevation_mask, weighting, sigma)
    with its defaults, ``ionosphere`` klobuchar or none."""
    o = _options(options)
    ionosphere, sigma = o["ionosphere"], o["sigma"]
    t = np.asarray(t_rx, dtype=float)
    prn = np.asarray(prn, dtype=np.int64)
    p1 = np.asarray(p1, dtype=float)
    n, k = len(t), len(prn)
    if p1.shape != (n, k):
        raise InputError(f"p1 must be (len(t_rx), len(prn)) = {(n, k)}, got {p1.shape}")
    present = np.isfinite(p1)
    sat = transmit_states(eph, np.tile(prn, n), np.repeat(t, k), np.where(present, p1, 0.0).ravel(), 1.0)
    sxyz = sat.xyz.reshape(n, k, 3)
    ok = present & sat.valid.reshape(n, k)
    rho0 = p1 + C_LIGHT * sat.clock.reshape(n, k)
    ura = eph.accuracy[np.maximum(sat.index, 0)].reshape(n, k)
    x = np.zeros((n, 4))
    used, sig, corr = ok.copy(), np.full((n, k), sigma), np.zeros((n, k))
    cov = np.full((n, 4, 4), np.nan)
    for p in range(_MAX_PASSES):
        if p:
            lat, lon, h = ecef_to_geodetic(x[:, :3])
            rot = earth_rotated_batch(sxyz, x[:, :3])
            los = np.einsum("nij,nkj->nki", R_enu_ecef(lat, lon), rot - x[:, None, :3])
            el = np.arctan2(los[..., 2], np.hypot(los[..., 0], los[..., 1]))
            az = np.mod(np.arctan2(los[..., 0], los[..., 1]), 2.0 * np.pi)
            used = ok & (el >= o["elevation_mask"])
            tropo = troposphere(lat[:, None], h[:, None], el) if o["troposphere_model"] else 0.0
            iono = 0.0
            if ionosphere == "klobuchar":
                tow = np.mod(t, SECONDS_PER_WEEK)[:, None]
                iono = klobuchar(lat[:, None], lon[:, None], az, el, tow, o["ion_alpha"], o["ion_beta"])
            corr = iono + tropo
            sig = error_sigmas(el, sigma, ura, iono, o["weighting"])
        solvable = used.sum(axis=1) >= 4
        x_new, cov = gauss_newton_batch(sxyz, rho0 - corr, sig, used & solvable[:, None], x)
        moved = np.linalg.norm(x_new[:, :3] - x[:, :3], axis=1)
        x = x_new
        if p and np.all(moved[solvable] < _SETTLED):
            break
    bad = used.sum(axis=1) < 4
    x[bad], cov[bad] = np.nan, np.nan
    return BatchFix(x, cov, used & ~bad[:, None], sxyz)


def _options(given) -> dict:
    """``given`` filled with ``spp``'s defaults and checked (InputError naming a wrong one)."""
    unknown = sorted(set(given) - set(BATCH_OPTIONS))
    if unknown:
        raise InputError(
            f"spp_batch: unknown option(s) {', '.join(unknown)}; it takes {', '.join(BATCH_OPTIONS)}"
        )
    defaults = {k: v.default for k, v in inspect.signature(spp).parameters.items() if k in BATCH_OPTIONS}
    o = {**defaults, **given}
    if o["ionosphere"] not in ("klobuchar", "none"):
        raise InputError(f"spp_batch: ionosphere must be klobuchar or none, got {o['ionosphere']!r}")
    if o["weighting"] not in WEIGHTING:
        raise InputError(f"weighting must be one of {', '.join(WEIGHTING)}, got {o['weighting']!r}")
    if o["ionosphere"] == "klobuchar" and (o["ion_alpha"] is None or o["ion_beta"] is None):
        raise InputError("ionosphere='klobuchar' needs ion_alpha and ion_beta")
    return o
