"""NEES/NIS series, their chi-square bounds against scipy.stats.chi2, and simulated consistent, overconfident
and underconfident estimators."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import binom, chi2

from locmap.errors import InputError
from locmap.evaluation.consistency import (
    average_over_runs,
    chi2_interval,
    consistency,
    fraction_within,
    nees_series,
    nis_series,
)


def _random_covs(rng, count, n):
    A = rng.normal(size=(count, n, n))
    return A @ np.swapaxes(A, -1, -2) + 0.1 * np.eye(n)


def _simulate(rng, runs, epochs, n, scale):
    """Errors drawn from N(0, P_k) while the estimator reports ``scale * P_k``: NEES series (runs, N)."""
    P = _random_covs(rng, epochs, n)
    L = np.linalg.cholesky(P)
    errors = np.einsum("kij,rkj->rki", L, rng.normal(size=(runs, epochs, n)))
    return nees_series(errors, np.broadcast_to(scale * P, (runs, epochs, n, n)))


def test_nees_equals_the_direct_inverse_computation():
    rng = np.random.default_rng(0)
    P = _random_covs(rng, 30, 3)
    e = rng.normal(size=(30, 3))
    direct = np.array([e[k] @ np.linalg.inv(P[k]) @ e[k] for k in range(30)])
    assert np.allclose(nees_series(e, P), direct, rtol=1e-10)
    assert np.allclose(nis_series(e, P), direct, rtol=1e-10)
    # leading Monte Carlo axis
    batch = nees_series(np.stack([e, 2 * e]), np.stack([P, P]))
    assert batch.shape == (2, 30) and np.allclose(batch[1], 4 * direct, rtol=1e-10)
    assert np.allclose(average_over_runs(batch), 2.5 * direct, rtol=1e-10)


def test_heading_errors_are_wrapped():
    P = np.broadcast_to(np.diag([1.0, 0.01]), (2, 2, 2))
    e = np.array([[0.5, 2 * np.pi - 0.1], [0.5, -0.1]])
    out = nees_series(e, P, angle_dims=[1])
    assert out == pytest.approx([0.25 + 1.0, 0.25 + 1.0])


@pytest.mark.parametrize("dof, runs, probability", [(1, 1, 0.95), (3, 50, 0.95), (2, 100, 0.99), (4, 7, 0.5)])
def test_chi2_interval_equals_scipy(dof, runs, probability):
    lo, hi = chi2_interval(dof, runs, probability)
    a = (1 - probability) / 2
    assert lo == pytest.approx(chi2.ppf(a, dof * runs) / runs, rel=1e-12)
    assert hi == pytest.approx(chi2.isf(a, dof * runs) / runs, rel=1e-12)


def test_chi2_interval_covers_simulated_averages_with_the_stated_probability():
    """Averages of 20 chi2(3) values fall inside the 95 % interval 95 % of the time: over 20000 seeded draws
    the count inside must pass a two-sided binomial test at false-alarm rate 1e-4."""
    rng = np.random.default_rng(1)
    avg = rng.chisquare(3, size=(20000, 20)).mean(axis=1)
    lo, hi = chi2_interval(3, 20, 0.95)
    inside = int(np.sum((avg >= lo) & (avg <= hi)))
    assert binom.ppf(0.5e-4, 20000, 0.95) <= inside <= binom.isf(0.5e-4, 20000, 0.95)


def test_fraction_within_uses_per_epoch_bounds():
    lo, hi = chi2.ppf([0.025, 0.975], 2)
    values = np.array(
        [lo * (1 - 1e-6), lo * (1 + 1e-6), 1.0, hi * (1 - 1e-6), hi * (1 + 1e-6), 3.0, 100.0, 0.0]
    )
    assert fraction_within(values, 2, 0.95) == pytest.approx(4 / 8)


def test_consistent_estimator_passes_and_miscalibrated_ones_fail():
    rng = np.random.default_rng(2)
    good = _simulate(rng, runs=100, epochs=60, n=3, scale=1.0)
    report = consistency(good, dof=3)  # (runs, N): runs read from the shape
    assert report.consistent
    assert report.lower == pytest.approx(chi2.ppf(0.025, 300) / 100)
    assert report.upper == pytest.approx(chi2.ppf(0.975, 300) / 100)
    assert report.lower <= report.mean <= report.upper
    assert report.fraction_inside >= 0.85
    assert consistency(average_over_runs(good), dof=3, runs=100) == report

    over = consistency(_simulate(rng, runs=100, epochs=60, n=3, scale=0.5), dof=3)
    assert not over.consistent and over.mean > over.upper and over.fraction_inside < 0.05
    under = consistency(_simulate(rng, runs=100, epochs=60, n=3, scale=2.0), dof=3)
    assert not under.consistent and under.mean < under.lower and under.fraction_inside < 0.05


def test_single_run_per_epoch_bounds():
    rng = np.random.default_rng(3)
    good = _simulate(rng, runs=1, epochs=400, n=2, scale=1.0)[0]
    report = consistency(good, dof=2)
    assert report.consistent and abs(report.fraction_inside - 0.95) < 0.04
    over = consistency(_simulate(rng, runs=1, epochs=400, n=2, scale=1 / 3)[0], dof=2)
    assert not over.consistent and over.fraction_inside < 0.85


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: nees_series(np.zeros((3, 2)), np.zeros((3, 3, 3))), "covs must have shape"),
        (
            lambda: nees_series(np.zeros((2, 2)), np.stack([np.eye(2), -np.eye(2)])),
            r"positive definite at index \(1,\)",
        ),
        (lambda: nees_series(np.zeros((1, 2)), np.array([[[1.0, 0.5], [0.0, 1.0]]])), "symmetric"),
        (lambda: nis_series(np.full((1, 1), np.nan), np.ones((1, 1, 1))), "NaN"),
        (lambda: nees_series(np.zeros((1, 2)), np.eye(2)[None], angle_dims=[2]), "angle_dims"),
        (lambda: chi2_interval(0, 1), "dof"),
        (lambda: chi2_interval(2, 0), "runs"),
        (lambda: chi2_interval(2, 1, 1.0), "probability"),
        (lambda: consistency(np.ones((4, 5)), 2, runs=3), "runs"),
        (lambda: consistency(np.array([1.0, -1.0]), 2), "non-negative"),
        (lambda: average_over_runs(np.ones(3)), r"\(runs, N\)"),
    ],
)
def test_bad_inputs_raise(call, match):
    with pytest.raises(InputError, match=match):
        call()
