"""The per-epoch sigma scale of multilaterate(estimate_scale=True) on simulated pseudoranges: it recovers
how optimistic the reported sigmas are, makes the covariance match the scatter, and resists outliers."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from locmap.geometry.wgs84 import geodetic_to_ecef
from locmap.positioning.multilateration import multilaterate, residual_scale

BIAS = 1234.5


def _geometry(rng, m):
    p = geodetic_to_ecef(np.deg2rad(37.4), np.deg2rad(-122.1), 30.0)
    up = p / np.linalg.norm(p)
    dirs = rng.normal(size=(m, 3))
    dirs /= np.linalg.norm(dirs, axis=1)[:, None]
    dirs[dirs @ up < 0.0] *= -1.0
    dirs = dirs[dirs @ up > 0.15]
    return p, p + 2.2e7 * dirs


def test_residual_scale_closed_form():
    e = np.array([-3.0, -1.0, 0.5, 2.0, 4.0, 6.0])  # median |e| = 2.5, M = 6, 4 unknowns
    assert residual_scale(e, 4) == pytest.approx(2.5 / stats.norm.ppf(0.75) * np.sqrt(6 / 2))
    assert residual_scale(0.1 * e, 4) == 1.0  # never below the reported sigmas
    assert residual_scale(e[:4], 4) == 1.0  # no redundancy: nothing to estimate


def test_estimated_scale_recovers_optimistic_sigmas_and_covariance():
    rng = np.random.default_rng(11)
    p, sats = _geometry(rng, 40)
    m = len(sats)
    truth = np.r_[p, BIAS]
    rho = np.linalg.norm(sats - p, axis=1) + BIAS
    reported = rng.uniform(1.0, 6.0, m)
    k_true = 2.0
    fixes = [
        multilaterate(sats, rho + rng.normal(0.0, k_true * reported), reported, estimate_scale=True)
        for _ in range(300)
    ]
    k = np.array([f.sigma_scale for f in fixes])
    assert np.median(k) == pytest.approx(k_true, rel=0.08)
    err = np.array([f.x for f in fixes]) - truth
    nees = np.einsum(
        "ni,ni->n", err, np.linalg.solve(np.array([f.cov for f in fixes]), err[..., None])[..., 0]
    )
    # with the reported sigmas the NEES would average 4 k^2 = 16; scaled it is near 4, somewhat above: the
    # median absolute residual (37 % efficient) of ~30 residuals scatters by ~20 %, and E[k^2 / k_hat^2] > 1
    assert 4.0 < nees.mean() < 6.0
    plain = multilaterate(sats, rho + rng.normal(0.0, k_true * reported), reported)
    assert plain.sigma_scale == 1.0


def test_estimated_scale_leaves_honest_sigmas_and_resists_an_outlier():
    rng = np.random.default_rng(12)
    p, sats = _geometry(rng, 40)
    rho = np.linalg.norm(sats - p, axis=1) + BIAS
    sigma = rng.uniform(1.0, 6.0, len(sats))
    noisy = rho + rng.normal(0.0, sigma)
    honest = multilaterate(sats, noisy, sigma, estimate_scale=True)
    assert honest.sigma_scale < 1.3
    bad = noisy.copy()
    bad[np.argmin(sigma)] += 300.0  # multipath on the most trusted pseudorange
    wls = multilaterate(sats, bad, sigma)
    robust = multilaterate(sats, bad, sigma, loss="cauchy", estimate_scale=True)
    clean = multilaterate(sats, noisy, sigma)
    assert robust.sigma_scale < 1.5  # the median ignores the one outlier
    assert np.linalg.norm(robust.x[:3] - clean.x[:3]) < 0.1 * np.linalg.norm(wls.x[:3] - clean.x[:3])
