"""Weighted nonlinear least squares: Monte Carlo covariance, closed forms, scipy, GN = LM, robust losses."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import least_squares
from scipy.stats import chi2

from locmap.errors import GeometryError, InputError
from locmap.estimation.least_squares import solve

BEACONS = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0], [10.0, 10.0], [5.0, -3.0]])
SIGMA = np.array([0.1, 0.2, 0.15, 0.1, 0.3])  # range noise per beacon [m]


def trilateration(z, beacons=BEACONS):
    """residuals z - |b - x| and H = d|b - x| / dx for 2-D ranges to known beacons."""
    residual = lambda x: z - np.linalg.norm(beacons - x, axis=1)
    jacobian = lambda x: (x - beacons) / np.linalg.norm(beacons - x, axis=1)[:, None]
    return residual, jacobian


def test_covariance_matches_the_monte_carlo_spread_of_the_estimates():
    """500 runs: sample covariance against P = (H^T R^-1 H)^-1, within 4 standard errors of each entry."""
    rng = np.random.default_rng(7)
    truth, R, runs = np.array([3.0, 4.0]), np.diag(SIGMA**2), 500
    ranges = np.linalg.norm(BEACONS - truth, axis=1)
    estimates, nees = np.zeros((runs, 2)), np.zeros(runs)
    for i in range(runs):
        res = solve(*trilateration(ranges + SIGMA * rng.standard_normal(5)), np.array([5.0, 5.0]), R)
        assert res.converged
        e = res.x - truth
        estimates[i], nees[i] = res.x, e @ np.linalg.solve(res.cov, e)
    H = trilateration(ranges)[1](truth)
    P = np.linalg.inv(H.T @ np.linalg.inv(R) @ H)
    C = np.cov(estimates.T)
    # for Gaussian estimates the sample covariance entry C_ij has variance (P_ii P_jj + P_ij^2) / N
    se = np.sqrt((np.outer(np.diag(P), np.diag(P)) + P**2) / runs)
    assert np.all(np.abs(C - P) <= 4.0 * se), (C, P)
    assert np.all(np.abs(estimates.mean(axis=0) - truth) <= 4.0 * np.sqrt(np.diag(P) / runs))
    # sum of NEES is chi-square with 2 N degrees of freedom
    lo, hi = chi2.ppf([0.0005, 0.9995], 2 * runs)
    assert lo <= nees.sum() <= hi


def test_linear_problem_gives_the_closed_form():
    rng = np.random.default_rng(8)
    H = rng.standard_normal((7, 3))
    z = rng.standard_normal(7)
    A = rng.standard_normal((7, 7))
    R = A @ A.T + 0.5 * np.eye(7)  # correlated noise
    res = solve(lambda x: z - H @ x, lambda x: H, np.zeros(3), R)
    Ri = np.linalg.inv(R)
    P = np.linalg.inv(H.T @ Ri @ H)
    np.testing.assert_allclose(res.x, P @ H.T @ Ri @ z, atol=1e-10)
    np.testing.assert_allclose(res.cov, P, atol=1e-10)
    np.testing.assert_allclose(res.residuals, z - H @ res.x, atol=1e-12)
    r = res.residuals
    np.testing.assert_allclose(res.cost, 0.5 * r @ Ri @ r, rtol=1e-10)
    assert res.converged and res.iterations <= 2


def test_agrees_with_scipy_and_lm_equals_gn():
    rng = np.random.default_rng(9)
    truth = np.array([6.0, 2.5])
    z = np.linalg.norm(BEACONS - truth, axis=1) + SIGMA * rng.standard_normal(5)
    residual, jacobian = trilateration(z)
    gn = solve(residual, jacobian, [1.0, 1.0], weights=1.0 / SIGMA**2)
    lm = solve(residual, jacobian, [1.0, 1.0], weights=1.0 / SIGMA**2, method="levenberg-marquardt")
    fd = solve(residual, None, [1.0, 1.0], weights=1.0 / SIGMA**2, method="levenberg-marquardt")
    ref = least_squares(lambda x: residual(x) / SIGMA, [1.0, 1.0], xtol=1e-14, ftol=1e-14, gtol=1e-14)
    for res in (gn, lm, fd):
        assert res.converged
        np.testing.assert_allclose(res.x, ref.x, atol=1e-8)
        np.testing.assert_allclose(res.cost, ref.cost, rtol=1e-8)
    np.testing.assert_allclose(lm.cov, gn.cov, atol=1e-10)
    np.testing.assert_allclose(fd.cov, gn.cov, rtol=1e-6)
    # weights are R^-1 for a diagonal R
    viaR = solve(residual, jacobian, [1.0, 1.0], np.diag(SIGMA**2))
    np.testing.assert_allclose(viaR.x, gn.x, atol=1e-12)
    np.testing.assert_allclose(viaR.cov, gn.cov, atol=1e-14)


def test_robust_losses_resist_an_outlier():
    beacons = np.array([[0, 0], [10, 0], [0, 10], [10, 10], [5, -4], [-4, 5], [14, 5], [5, 14]], float)
    truth = np.array([4.0, 6.0])
    rng = np.random.default_rng(10)
    z = np.linalg.norm(beacons - truth, axis=1) + 0.05 * rng.standard_normal(8)
    z[2] += 4.0  # one reflected range
    residual, jacobian = trilateration(z, beacons)
    plain = solve(residual, jacobian, [5.0, 5.0], weights=np.full(8, 400.0))
    assert np.linalg.norm(plain.x - truth) > 0.5
    for loss in ("huber", "cauchy"):
        for method in ("gauss-newton", "levenberg-marquardt"):
            robust = solve(
                residual, jacobian, [5.0, 5.0], weights=np.full(8, 400.0), loss=loss, method=method
            )
            assert robust.converged, robust.status
            assert np.linalg.norm(robust.x - truth) < 0.1, (loss, method, robust.x)
    # without outliers and with a wide loss scale, Huber is plain least squares
    z_clean = np.linalg.norm(beacons - truth, axis=1) + 0.05 * rng.standard_normal(8)
    r2, j2 = trilateration(z_clean, beacons)
    a = solve(r2, j2, [5.0, 5.0], weights=np.full(8, 400.0))
    b = solve(r2, j2, [5.0, 5.0], weights=np.full(8, 400.0), loss="huber", loss_scale=100.0)
    np.testing.assert_allclose(b.x, a.x, atol=1e-10)


def test_rank_deficient_geometry_raises():
    residual, jacobian = trilateration(np.array([5.0]), BEACONS[:1])
    with pytest.raises(GeometryError, match="the geometry does not determine the solution: rank 1 of 2"):
        solve(residual, jacobian, [3.0, 4.0])
    line = np.array([[0.0, 0.0], [4.0, 0.0], [9.0, 0.0]])  # collinear beacons, estimate on their line
    residual, jacobian = trilateration(np.array([2.0, 2.0, 7.0]), line)
    with pytest.raises(GeometryError, match="rank 1 of 2"):
        solve(residual, jacobian, [2.0, 0.0], method="levenberg-marquardt")


def test_user_mistakes_raise_input_errors():
    residual, jacobian = trilateration(np.ones(5))
    with pytest.raises(InputError, match="x0 must be a 1-D array"):
        solve(residual, jacobian, np.zeros((2, 1)))
    with pytest.raises(InputError, match=r"R must have shape \(5, 5\)"):
        solve(residual, jacobian, [1.0, 1.0], np.eye(4))
    with pytest.raises(InputError, match=r"jacobian_fn must return shape \(5, 2\)"):
        solve(residual, lambda x: jacobian(x).T, [1.0, 1.0])
    with pytest.raises(InputError, match="either R or weights"):
        solve(residual, jacobian, [1.0, 1.0], np.eye(5), weights=np.ones(5))
    with pytest.raises(InputError, match="method must be one of"):
        solve(residual, jacobian, [1.0, 1.0], method="newton")
    with pytest.raises(InputError, match="loss must be"):
        solve(residual, jacobian, [1.0, 1.0], loss="l1")
    with pytest.raises(InputError, match="weights must be positive"):
        solve(residual, jacobian, [1.0, 1.0], weights=-np.ones(5))
    with pytest.raises(InputError, match="NaN"):
        solve(lambda x: np.full(5, np.nan), jacobian, [1.0, 1.0])
    with pytest.raises(InputError, match="positive definite"):
        solve(residual, jacobian, [1.0, 1.0], -np.eye(5))
