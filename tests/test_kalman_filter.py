"""The linear Kalman filter against filterpy, its three update forms, the information form and (12.13)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import chi2, multivariate_normal

from conftest import reference
from locmap import Gaussian
from locmap.estimation import information, kalman
from locmap.estimation.linear_gaussian import LinearGaussianModel, simulate

STEPS = 60


def random_spd(rng, n, floor=0.05):
    G = rng.normal(size=(n, n))
    return G @ G.T / n + floor * np.eye(n)


def random_system(seed):
    """A random controlled linear system (spectral radius near 1), its prior, inputs and measurements."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 7))
    k = int(rng.integers(1, n + 1))
    m = int(rng.integers(1, 3))
    A = rng.normal(size=(n, n))
    F = A / np.max(np.abs(np.linalg.eigvals(A))) * rng.uniform(0.9, 1.02)
    model = LinearGaussianModel(
        F, rng.normal(size=(k, n)), random_spd(rng, n), random_spd(rng, k), B=rng.normal(size=(n, m))
    )
    prior = Gaussian(rng.normal(size=n), random_spd(rng, n, floor=0.5))
    us = rng.normal(size=(STEPS - 1, m))
    _, zs = simulate(model, prior, STEPS, rng, us=us)
    return model, prior, us, zs


def close(ours, theirs, tol=1e-9):
    theirs = np.asarray(theirs, dtype=float)
    np.testing.assert_allclose(ours, theirs, rtol=tol, atol=tol * max(1.0, np.abs(theirs).max()))


def filterpy_filter(model, prior):
    fp = reference("filterpy.kalman")
    n, k = model.state_dim, model.measurement_dim
    f = fp.KalmanFilter(dim_x=n, dim_z=k, dim_u=model.input_dim)
    f.F, f.H, f.Q, f.R, f.B = model.F, model.H, model.Q, model.R, model.B
    f.x = prior.mean.reshape(-1, 1).copy()
    f.P = prior.cov.copy()
    return f


@pytest.mark.parametrize("form", ["standard", "joseph", "alternative"])
@pytest.mark.parametrize("seed", range(6))
def test_functions_equal_filterpy(seed, form):
    # filterpy's update uses the Joseph form (I-KH)P(I-KH)^T + KRK^T and the gain P H^T S^-1; ours must agree
    # with it in every form, step by step, in the mean, covariance, innovation, S, gain, NIS and likelihood.
    model, belief, us, zs = random_system(seed)
    ref = filterpy_filter(model, belief)
    for i, z in enumerate(zs):
        if i > 0:
            belief = kalman.predict(belief, model.F, model.Q, model.B, us[i - 1])
            ref.predict(u=us[i - 1].reshape(-1, 1))
            close(belief.mean, ref.x.ravel())
            close(belief.cov, ref.P)
        belief, info = kalman.update(belief, z, model.H, model.R, form=form)
        ref.update(z)
        close(belief.mean, ref.x.ravel())
        close(belief.cov, ref.P)
        close(info.innovation, ref.y.ravel())
        close(info.S, ref.S)
        close(info.K, ref.K)
        close(info.nis, ref.mahalanobis**2)
        close(info.log_likelihood, ref.log_likelihood)
        assert info.accepted


@pytest.mark.parametrize("form", ["standard", "joseph"])
@pytest.mark.parametrize("seed", range(6))
def test_class_equals_filterpy(seed, form):
    model, prior, us, zs = random_system(100 + seed)
    ref = filterpy_filter(model, prior)
    kf = kalman.KalmanFilter.from_model(model, prior, form=form)
    for i, z in enumerate(zs):
        if i > 0:
            kf.predict(us[i - 1])
            ref.predict(u=us[i - 1].reshape(-1, 1))
            close(kf.cov, ref.P)
        kf.update(z)
        ref.update(z)
        close(kf.mean, ref.x.ravel())
        close(kf.cov, ref.P)
        close(kf.K, ref.K)
        close(kf.nis, ref.mahalanobis**2)
        close(kf.log_likelihood, ref.log_likelihood)
    close(kf.belief.cov, ref.P)


@pytest.mark.parametrize("seed", range(10))
def test_update_forms_agree(seed):
    rng = np.random.default_rng(200 + seed)
    n, k = 5, int(rng.integers(1, 6))
    prior = Gaussian(rng.normal(size=n), random_spd(rng, n))
    H, R, z = rng.normal(size=(k, n)), random_spd(rng, k), rng.normal(size=k)
    out = {form: kalman.update(prior, z, H, R, form=form) for form in kalman.FORMS}
    post, info = out["standard"]
    for form in ("joseph", "alternative"):
        close(out[form][0].mean, post.mean, 1e-10)
        close(out[form][0].cov, post.cov, 1e-10)
        close(out[form][1].K, info.K, 1e-10)
    # the alternative gain (12.10) K = P+ H^T R^-1 with the posterior covariance
    close(post.cov @ H.T @ np.linalg.inv(R), info.K, 1e-10)


@pytest.mark.parametrize("seed", range(4))
def test_information_form_agrees_with_covariance_form(seed):
    model, belief, us, zs = random_system(300 + seed)
    info = information.to_information(belief)
    close(information.to_gaussian(info).cov, belief.cov)
    for i, z in enumerate(zs[:30]):
        if i > 0:
            belief = kalman.predict(belief, model.F, model.Q, model.B, us[i - 1])
            info = information.predict(info, model.F, model.Q, model.B, us[i - 1])
        belief, _ = kalman.update(belief, z, model.H, model.R)
        info = information.update(info, z, model.H, model.R)
        back = information.to_gaussian(info)
        close(back.mean, belief.mean, 1e-8)
        close(back.cov, belief.cov, 1e-8)
        close(info.Y, np.linalg.inv(belief.cov), 1e-8)


def test_information_from_no_prior_is_weighted_least_squares():
    # Y = 0 is "nothing known"; after stacked measurements the belief is the WLS estimate and its covariance
    rng = np.random.default_rng(7)
    n = 3
    info = information.InformationBelief(np.zeros(n), np.zeros((n, n)))
    Hs, Rs, zs = [], [], []
    for _ in range(4):
        H, R, z = rng.normal(size=(2, n)), random_spd(rng, 2), rng.normal(size=2)
        info = information.update(info, z, H, R)
        Hs.append(H), Rs.append(R), zs.append(z)
    H = np.vstack(Hs)
    W = np.linalg.inv(np.block([[Rs[i] if i == j else np.zeros((2, 2)) for j in range(4)] for i in range(4)]))
    P = np.linalg.inv(H.T @ W @ H)
    got = information.to_gaussian(info)
    close(got.cov, P, 1e-10)
    close(got.mean, P @ H.T @ W @ np.concatenate(zs), 1e-10)
    # and predicting zero information keeps it zero
    F = rng.normal(size=(n, n)) + 2 * np.eye(n)
    empty = information.predict(information.InformationBelief(np.zeros(n), np.zeros((n, n))), F, np.eye(n))
    close(empty.Y, np.zeros((n, n)))


@pytest.mark.parametrize("seed", range(4))
def test_predict_ahead_equals_repeated_predict(seed):
    model, belief, us, _ = random_system(400 + seed)
    steps = 7
    by_steps = belief
    for j in range(steps):
        by_steps = kalman.predict(by_steps, model.F, model.Q, model.B, us[j])
    ahead = kalman.predict_ahead(belief, model.F, model.Q, steps, model.B, us[:steps])
    close(ahead.mean, by_steps.mean, 1e-10)
    close(ahead.cov, by_steps.cov, 1e-10)
    # a constant input, and no input: (12.13) x(k+m|k) = F^m x(k|k)
    held = belief
    for _ in range(steps):
        held = kalman.predict(held, model.F, model.Q, model.B, us[0])
    close(kalman.predict_ahead(belief, model.F, model.Q, steps, model.B, us[0]).mean, held.mean, 1e-10)
    free = kalman.predict_ahead(belief, model.F, model.Q, steps)
    close(free.mean, np.linalg.matrix_power(model.F, steps) @ belief.mean, 1e-10)


def test_gate_accepts_normal_and_rejects_gross_outlier():
    prior = Gaussian(np.zeros(2), np.eye(2))
    H, R = np.eye(2), np.eye(2)
    post, info = kalman.update(prior, np.array([0.5, -0.3]), H, R, gate=0.99)
    assert info.accepted
    close(post.mean, [0.25, -0.15], 1e-12)
    close(post.cov, 0.5 * np.eye(2), 1e-12)
    close(info.nis, (0.25 + 0.09) / 2, 1e-12)
    close(info.log_likelihood, multivariate_normal([0, 0], 2 * np.eye(2)).logpdf([0.5, -0.3]), 1e-12)
    out, info = kalman.update(prior, np.array([20.0, 20.0]), H, R, gate=0.99)
    assert not info.accepted
    assert info.nis == pytest.approx(400.0) and info.nis > chi2.ppf(0.99, 2)
    assert out is prior
