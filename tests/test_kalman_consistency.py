"""Seeded Monte Carlo on the constant-velocity Gauss-Markov model (12.2)-(12.4): NEES, NIS in chi2 bounds."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import binom, chi2

from locmap import Gaussian
from locmap.estimation.kalman import KalmanFilter
from locmap.estimation.linear_gaussian import constant_velocity, simulate

RUNS, N = 120, 50
MODEL = constant_velocity(dim=2, dt=0.5, q=0.5, r=0.7)
PRIOR = Gaussian(np.array([1.0, -2.0, 0.5, 0.3]), np.diag([3.0, 3.0, 0.5, 0.5]))


@pytest.fixture(scope="module")
def truth():
    rng = np.random.default_rng(12)
    return [simulate(MODEL, PRIOR, N, rng) for _ in range(RUNS)]


def nees_nis(truth, R):
    """NEES (RUNS, N) of the filtered state and NIS (RUNS, N) of a KF that assumes measurement noise R."""
    nees, nis = np.empty((RUNS, N)), np.empty((RUNS, N))
    for r, (x, zs) in enumerate(truth):
        kf = KalmanFilter(MODEL.F, MODEL.H, MODEL.Q, R, PRIOR)
        for k, z in enumerate(zs):
            if k > 0:
                kf.predict()
            kf.update(z)
            nis[r, k] = kf.nis
            e = x[k] - kf.mean
            nees[r, k] = e @ np.linalg.solve(kf.cov, e)
    return nees, nis


def bounds(dof):
    """95 % two-sided bounds of an average over RUNS runs: chi-square with dof * RUNS dof, divided by RUNS."""
    return chi2.ppf([0.025, 0.975], dof * RUNS) / RUNS


def test_average_nees_and_nis_inside_chi2_bounds(truth):
    nees, nis = nees_nis(truth, MODEL.R)
    for value, dof in ((nees, MODEL.state_dim), (nis, MODEL.measurement_dim)):
        lo, hi = bounds(dof)
        per_step = value.mean(axis=0)
        # each step's run-average is one draw of the bounded statistic; so is the time average (conservative)
        assert lo < per_step.mean() < hi, (lo, per_step.mean(), hi)
        # about 95 % of the N steps inside: fewer than the binomial 0.1 % quantile would be a failure
        assert np.sum((per_step > lo) & (per_step < hi)) >= binom.ppf(0.001, N, 0.95)
    # innovations of the optimal filter are white: all N * RUNS NIS together are chi-square(k * N * RUNS)
    k = MODEL.measurement_dim
    lo, hi = chi2.ppf([0.025, 0.975], k * N * RUNS) / (N * RUNS)
    assert lo < nis.mean() < hi


def test_mistuned_filter_fails_the_same_bounds(truth):
    # the test has power: a filter that thinks the sensor is 2x noisier (R x 4) is caught by both statistics
    nees, nis = nees_nis(truth, 4.0 * MODEL.R)
    for value, dof in ((nees, MODEL.state_dim), (nis, MODEL.measurement_dim)):
        lo, _ = bounds(dof)
        assert value.mean() < lo
