"""Rao-Blackwellized sensor calibration and the calibrated command model of MCL: against filterpy's Kalman
update, the joint Gaussian of stacked readings, the Gauss-Markov closed form and the EKF's motion model."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import multivariate_normal

from conftest import reference
from locmap.estimation.particles import ParticleSet
from locmap.geometry.angles import wrap
from locmap.localization.calibration import CommandCalibration, SensorCalibration
from locmap.localization.particle import (
    MCL,
    CalibratedUnicycle,
    MCLBelief,
    calibrated_update,
    kernel_jitter,
    propagate_calibration,
)

M = 3  # landmarks
SENSOR = SensorCalibration(common_std=0.1)
R = np.diag([0.07, 0.02]) ** 2
LANDMARKS = np.array([[3.0, 1.0], [-1.0, 4.0], [2.0, -2.5]])


def _prior(rng, n_particles: int, spread: float):
    """Particles [pose (3), 5 command states, theta (5 + M)] near one pose and a random SPD covariance."""
    mean, var = SENSOR.prior(M)
    pose = np.array([0.2, -0.3, 0.4]) + rng.normal(0, spread, (n_particles, 3))
    theta = mean + rng.normal(0, 0.05, (n_particles, len(mean)))
    states = np.column_stack([pose, np.ones((n_particles, 5)), theta])
    A = rng.normal(0, 0.02, (len(mean), len(mean)))
    return states, np.diag(var) + A @ A.T


def _h(pose, landmark, row):
    """The measurement matrix (2, 5 + M) and the true bearing of a reading, written out independently."""
    d = landmark - pose[:2]
    r, b = math.hypot(*d), wrap(math.atan2(d[1], d[0]) - pose[2])
    H = np.zeros((2, 5 + M))
    H[0, [0, 1, 2, 4, 5 + row]] = r, b * b * r, 1.0, 1.0, 1.0
    H[1, 3] = 1.0
    return H, b


def test_one_particle_update_is_filterpys_kalman_update():
    filterpy = reference("filterpy.kalman")
    rng = np.random.default_rng(11)
    states, C = _prior(rng, 1, 0.0)
    z = np.array([3.2, 0.05])
    out = calibrated_update(states, 8, C, LANDMARKS[0], 0, z, R, np.zeros(1))
    H, b = _h(states[0, :3], LANDMARKS[0], 0)
    kf = filterpy.KalmanFilter(dim_x=5 + M, dim_z=2)
    kf.x, kf.P, kf.H, kf.R = states[0, 8:].copy(), C.copy(), H, R
    kf.update(z - np.array([0.0, b]))
    np.testing.assert_allclose(out.states[0, 8:], kf.x, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(out.cov, kf.P, rtol=1e-8, atol=1e-12)
    assert out.log_likelihood[0] == pytest.approx(kf.log_likelihood, rel=1e-10)
    np.testing.assert_array_equal(out.states[0, :8], states[0, :8])


def test_sequential_marginals_are_the_joint_density_of_correlated_readings():
    """Three readings sharing the calibration and the common error: the product of the sequential marginal
    likelihoods is the joint Gaussian of the stacked readings (readings not treated as independent)."""
    rng = np.random.default_rng(12)
    states, C = _prior(rng, 1, 0.0)
    z = np.array([[3.0, 0.3], [4.1, 1.2], [3.4, -1.1]])
    ll, s, cov = 0.0, states, C
    for j in range(M):
        out = calibrated_update(s, 8, cov, LANDMARKS[j], j, z[j], R, np.zeros(1))
        ll, s, cov = ll + out.log_likelihood[0], out.states, out.cov
    Hs, bs = zip(*(_h(states[0, :3], LANDMARKS[j], j) for j in range(M)), strict=True)
    H = np.vstack(Hs)
    mean = H @ states[0, 8:] + np.ravel([[0.0, b] for b in bs])
    S = H @ C @ H.T + np.kron(np.eye(M), R)
    assert ll == pytest.approx(multivariate_normal(mean, S).logpdf(z.ravel()), rel=1e-10)
    independent = sum(
        multivariate_normal(mean[2 * j : 2 * j + 2], S[2 * j : 2 * j + 2, 2 * j : 2 * j + 2]).logpdf(z[j])
        for j in range(M)
    )
    assert abs(independent - ll) > 0.1  # the shared errors matter


def test_shared_covariance_is_the_weighted_average_of_particle_posteriors():
    rng = np.random.default_rng(13)
    states, C = _prior(rng, 5, 0.3)
    lw = np.log(rng.uniform(0.1, 1.0, 5))
    z = np.array([3.0, 0.1])
    out = calibrated_update(states, 8, C, LANDMARKS[0], 0, z, R, lw)
    w = np.exp(lw + out.log_likelihood)
    w /= w.sum()
    posts = []
    for i in range(5):
        H, _ = _h(states[i, :3], LANDMARKS[0], 0)
        S = H @ C @ H.T + R
        posts.append(C - C @ H.T @ np.linalg.solve(S, H @ C))
        K = C @ H.T @ np.linalg.inv(S)
        nu = z - H @ states[i, 8:] - [0.0, _h(states[i, :3], LANDMARKS[0], 0)[1]]
        nu[1] = wrap(nu[1])
        np.testing.assert_allclose(out.states[i, 8:], states[i, 8:] + K @ nu, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(out.cov, np.einsum("p,pij->ij", w, posts), rtol=1e-9, atol=1e-12)


def test_outlier_mixture_weights_and_damps_the_step():
    rng = np.random.default_rng(14)
    states, C = _prior(rng, 1, 0.0)
    z = np.array([9.0, 0.05])  # far from the predicted range
    p, c = 0.05, 1.0 / (10.0 * 2 * math.pi)
    pure = calibrated_update(states, 8, C, LANDMARKS[0], 0, z, R, np.zeros(1))
    mixed = calibrated_update(states, 8, C, LANDMARKS[0], 0, z, R, np.zeros(1), p, c)
    n = math.exp(pure.log_likelihood[0])
    assert mixed.log_likelihood[0] == pytest.approx(math.log((1 - p) * n + p * c))
    gamma = (1 - p) * n / ((1 - p) * n + p * c)
    assert mixed.inlier[0] == pytest.approx(gamma) and gamma < 1e-3
    np.testing.assert_allclose(mixed.states - states, gamma * (pure.states - states), atol=1e-12)


def test_range_errors_follow_the_gauss_markov_closed_form():
    rng = np.random.default_rng(15)
    states, C = _prior(rng, 4, 0.1)
    dt = 1.7
    out, C1 = propagate_calibration(states, 8, C, SENSOR, dt)
    a = np.ones(5 + M)
    a[4] = math.exp(-dt / SENSOR.common_tau)
    a[5:] = math.exp(-dt / SENSOR.range_error_tau)
    _, var = SENSOR.prior(M)
    Q = np.diag((1 - a * a) * var * (np.arange(5 + M) >= 4))
    np.testing.assert_allclose(C1, np.diag(a) @ C @ np.diag(a) + Q, rtol=1e-12)
    np.testing.assert_allclose(out[:, 8:], states[:, 8:] * a, rtol=1e-12)
    _, C_inf = propagate_calibration(states, 8, C, SENSOR, 1e4)  # forgets: back to the stationary std
    np.testing.assert_allclose(np.diag(C_inf)[4:], var[4:], rtol=1e-9)


@pytest.mark.parametrize("u", [[0.05, 0.02], [0.0, 0.06], [0.0, 0.0], [0.04, -0.03]])
def test_noise_free_command_step_is_the_ekfs_calibrated_step(u):
    """Moving, turning in place and standing still: the particle model without noise is the EKF's."""
    rng = np.random.default_rng(16)
    x = np.column_stack(
        [rng.normal(0, 1, (6, 3)), rng.uniform(0.9, 1.1, 6), rng.uniform(0.5, 1.0, 6), rng.normal(0, 0.05, 6)]
    )
    x = np.column_stack([x, rng.uniform(0.4, 1.2, 6), rng.uniform(0.3, 0.9, 6)])
    dt = 0.1
    model = CalibratedUnicycle(bias_tau=2.0)
    got = model.step(np.array(u), dt).f(x, np.array([*u, 0.0]))
    want = CommandCalibration(bias_tau=2.0).step(dt).f(x, np.array(u))
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-15)


def test_command_noise_and_diffusion_moments():
    """The turn-rate error's innovation is sigma_b^2 (1 - exp(-2 dt / tau)); the slow noises walk each scale
    with the variance of its density over the time it acts and diffuse the pose only while the robot moves."""
    model = CalibratedUnicycle(bias_tau=2.0)
    U = model.step(np.array([0.05, 0.02]), 0.5).noise(np.diag([1e-4, 4e-4]), 0.05)
    np.testing.assert_allclose(U, np.diag([1e-4, 4e-4, 0.05**2 * (1 - math.exp(-0.5))]), rtol=1e-12)
    rng = np.random.default_rng(17)
    x = np.tile([1.0, 2.0, 3.1, 1.0, 0.8, 0.01, 0.8, 0.6, 5.0], (200000, 1))
    out = model.diffuse(x, 4.0, 1.0, (0.002, 0.01), (0.03, 0.01), rng)  # 4 s moving, 1 s turning in place
    d = out - x
    d[:, 2] = wrap(d[:, 2])
    want = [0.03**2 * 5, 0.03**2 * 5, 0.01**2 * 5, 0.002**2 * 4, 0.01**2 * 4, 0.0, 0.002**2 * 4, 0.01**2, 0.0]
    np.testing.assert_allclose(d.var(axis=0), want, rtol=0.02, atol=1e-15)
    still = model.diffuse(x[:10], 0.0, 0.0, (0.002, 0.01), (0.03, 0.01), rng)
    np.testing.assert_allclose(still[:, :3], x[:10, :3], rtol=0, atol=1e-15)


def test_kernel_jitter_has_the_bandwidth_scaled_covariance():
    rng = np.random.default_rng(18)
    cov = np.array([[0.04, 0.01, 0.002], [0.01, 0.09, -0.003], [0.002, -0.003, 0.01]])
    n = 200000
    d = kernel_jitter(cov, n, rng)
    h = (4 / 5) ** (1 / 7) * n ** (-1 / 7)  # Silverman's rule for d = 3
    np.testing.assert_allclose(np.cov(d.T), h * h * cov, rtol=0.02, atol=2e-6)
    assert kernel_jitter(np.zeros((3, 3)), 10, rng) == pytest.approx(np.zeros((10, 3)))


def test_regularized_resampling_keeps_the_cloud_from_collapsing():
    """One particle holds nearly all weight: plain resampling copies it, the regularized one spreads the
    copies by the kernel around it."""
    rng = np.random.default_rng(19)
    states = np.column_stack([rng.normal(0, 0.1, (1000, 2)), rng.normal(0, 0.05, 1000)])
    lw = np.full(1000, -30.0)
    lw[:5] = 0.0
    belief = MCLBelief(ParticleSet(states, lw))
    plain, _ = MCL(extent=(-1, 1, -1, 1)).resample(belief, rng)
    reg, _ = MCL(extent=(-1, 1, -1, 1), regularize=True).resample(belief, rng)
    assert len(np.unique(plain.particles.states[:, 0])) <= 5
    assert len(np.unique(reg.particles.states[:, 0])) == 1000
    np.testing.assert_allclose(reg.particles.mean(), belief.pose()[0], atol=0.02)
