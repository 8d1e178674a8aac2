"""The RTS smoother: equal to batch conditioning of the joint Gaussian, better than the filter, consistent."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import binom, chi2

from locmap import Gaussian
from locmap.estimation.linear_gaussian import LinearGaussianModel, constant_velocity, simulate
from locmap.estimation.smoother import rts_smooth, run_kalman


def joint_posterior(model, prior, zs, us, upto):
    """Mean and marginal covariances of x_0..x_{N-1} given z_0..z_upto, conditioning the stacked Gaussian."""
    F, H, Q, B = model.F, model.H, model.Q, model.B
    N, n = zs.shape[0], model.state_dim
    means = [prior.mean]
    for k in range(1, N):
        means.append(F @ means[-1] + B @ us[k - 1])
    # Cov(x_i, x_j) for i <= j: Cov(x_i, x_i) F^(j-i)T; Cov(x_i, x_i) = F Cov(x_{i-1}, x_{i-1}) F^T + Q
    marg = [prior.cov]
    for _ in range(1, N):
        marg.append(F @ marg[-1] @ F.T + Q)
    Sxx = np.zeros((N * n, N * n))
    for i in range(N):
        block = marg[i]
        for j in range(i, N):
            Sxx[i * n : (i + 1) * n, j * n : (j + 1) * n] = block
            Sxx[j * n : (j + 1) * n, i * n : (i + 1) * n] = block.T
            block = block @ F.T
    m = upto + 1
    Hb = np.kron(np.eye(N)[:m], H)
    Szz = Hb @ Sxx @ Hb.T + np.kron(np.eye(m), model.R)
    G = np.linalg.solve(Szz, Hb @ Sxx).T
    mean = np.concatenate(means) + G @ (zs[:m].ravel() - Hb @ np.concatenate(means))
    cov = Sxx - G @ Hb @ Sxx
    return mean.reshape(N, n), np.array([cov[i * n : (i + 1) * n, i * n : (i + 1) * n] for i in range(N)])


@pytest.mark.parametrize("seed", range(3))
def test_smoother_and_filter_equal_batch_conditioning(seed):
    rng = np.random.default_rng(seed)
    cv = constant_velocity(dim=2, dt=0.7, q=0.4, r=0.6)
    model = LinearGaussianModel(cv.F, cv.H, cv.Q, cv.R, B=rng.normal(size=(4, 1)))
    prior = Gaussian(rng.normal(size=4), np.diag([4.0, 4.0, 1.0, 1.0]))
    N = 8
    us = rng.normal(size=(N - 1, 1))
    _, zs = simulate(model, prior, N, rng, us=us)
    run = run_kalman(model, zs, prior, us=us)
    means_s, covs_s = rts_smooth(run.means_f, run.covs_f, run.means_p, run.covs_p, model.F)
    mean_b, cov_b = joint_posterior(model, prior, zs, us, N - 1)
    np.testing.assert_allclose(means_s, mean_b, rtol=1e-8, atol=1e-8)
    np.testing.assert_allclose(covs_s, cov_b, rtol=1e-8, atol=1e-10)
    for k in (0, 3, N - 1):  # the filter at step k conditions on z_0..z_k
        mean_k, cov_k = joint_posterior(model, prior, zs, us, k)
        np.testing.assert_allclose(run.means_f[k], mean_k[k], rtol=1e-8, atol=1e-8)
        np.testing.assert_allclose(run.covs_f[k], cov_k[k], rtol=1e-8, atol=1e-10)
    # per-step F (N, n, n), as the EKF passes its Jacobians, gives the same
    per_step = rts_smooth(
        run.means_f, run.covs_f, run.means_p, run.covs_p, np.broadcast_to(model.F, (N, 4, 4))
    )
    np.testing.assert_allclose(per_step[0], means_s, rtol=1e-12, atol=1e-12)


def test_smoother_beats_filter_and_is_consistent():
    runs, N = 150, 40
    model = constant_velocity(dim=2, dt=1.0, q=0.2, r=1.5)
    prior = Gaussian(np.array([0.0, 0.0, 1.0, 0.5]), np.diag([5.0, 5.0, 1.0, 1.0]))
    rng = np.random.default_rng(2024)
    err_f, err_s, nees_s = [], [], []
    for _ in range(runs):
        x, zs = simulate(model, prior, N, rng)
        run = run_kalman(model, zs, prior)
        means_s, covs_s = rts_smooth(run.means_f, run.covs_f, run.means_p, run.covs_p, model.F)
        err_f.append(run.means_f - x)
        e = means_s - x
        err_s.append(e)
        nees_s.append(np.einsum("ki,ki->k", e, np.linalg.solve(covs_s, e[..., None])[..., 0]))
    mse_f = np.mean(np.square(err_f), axis=(0, 1))
    mse_s = np.mean(np.square(err_s), axis=(0, 1))
    assert np.all(mse_s < 0.8 * mse_f), (mse_s, mse_f)
    # average smoothed NEES over runs, per step: chi-square with n * runs dof, divided by runs
    n = model.state_dim
    lo, hi = chi2.ppf([0.025, 0.975], n * runs) / runs
    anees = np.mean(nees_s, axis=0)
    assert lo < anees.mean() < hi, (lo, anees.mean(), hi)
    assert np.sum((anees > lo) & (anees < hi)) >= binom.ppf(0.001, N, 0.95)
