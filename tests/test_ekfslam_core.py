"""EKF-SLAM's sparse steps against the dense textbook EKF, finite differences and Monte Carlo."""

from __future__ import annotations

import numpy as np
import pytest

from locmap.errors import InputError
from locmap.estimation.jacobians import numerical_jacobian
from locmap.geometry.angles import wrap
from locmap.models.motion import Unicycle
from locmap.models.sensors import RangeBearing
from locmap.slam.ekf_slam import EkfSlam

SENSOR = RangeBearing(offset=np.array([0.3, -0.1, 0.05]))
R = np.diag([0.05**2, np.deg2rad(2.0) ** 2])


def _random_slam(rng, m=6):
    """A belief with ``m`` landmarks and a dense, positive definite covariance."""
    slam = EkfSlam([1.0, -2.0, 0.4], np.diag([0.04, 0.03, 0.01]), SENSOR, R, capacity=2)
    for _ in range(m):
        slam.add_landmark([rng.uniform(2.0, 6.0), rng.uniform(-1.5, 1.5)])
        slam.predict(Unicycle(), [0.5, 0.1], np.diag([0.01, 0.003]))
    return slam


def _dense_h(x, slot):
    zhat = SENSOR.h(x[:3], x[3 + 2 * slot : 5 + 2 * slot])
    return zhat


def test_update_equals_dense_ekf():
    rng = np.random.default_rng(1)
    slam = _random_slam(rng)
    x, P = slam.mean.copy(), slam.cov.copy()
    n, slot = len(x), 3
    z = _dense_h(x, slot) + np.array([0.07, -0.02])
    H = numerical_jacobian(lambda s: _dense_h(s, slot), x, diff=SENSOR.residual)
    S = H @ P @ H.T + R
    K = P @ H.T @ np.linalg.inv(S)
    nu = SENSOR.residual(z, _dense_h(x, slot))
    A = np.eye(n) - K @ H
    P_ref = A @ P @ A.T + K @ R @ K.T  # Joseph form, full n x n products
    x_ref = x + K @ nu
    info = slam.update(slot, z)
    assert info.accepted
    np.testing.assert_allclose(info.S, S, rtol=1e-6)
    np.testing.assert_allclose(slam.mean, x_ref, atol=1e-7)
    np.testing.assert_allclose(slam.cov, P_ref, atol=1e-8)
    assert np.array_equal(slam.cov, slam.cov.T)
    assert info.nis == pytest.approx(nu @ np.linalg.solve(S, nu))


def test_prediction_equals_dense_and_leaves_the_map_block():
    rng = np.random.default_rng(2)
    slam = _random_slam(rng)
    x, P = slam.mean.copy(), slam.cov.copy()
    n = len(x)
    u, U = np.array([0.4, -0.2]), np.diag([0.02, 0.005])
    F_r, G_r = Unicycle().jacobians(x[:3], u)
    F = np.eye(n)
    F[:3, :3] = F_r
    G = np.zeros((n, 2))
    G[:3] = G_r
    slam.predict(Unicycle(), u, U)
    np.testing.assert_allclose(slam.cov, F @ P @ F.T + G @ U @ G.T, atol=1e-12)
    assert np.array_equal(slam.cov[3:, 3:], P[3:, 3:])
    np.testing.assert_allclose(slam.mean[:3], Unicycle().f(x[:3], u))
    assert np.array_equal(slam.mean[3:], x[3:])


def test_landmark_initialization_cross_covariances_against_monte_carlo():
    rng = np.random.default_rng(3)
    slam = _random_slam(rng, m=2)
    x, P = slam.mean.copy(), slam.cov.copy()
    z = np.array([3.0, 0.6])
    slot = slam.add_landmark(z, label=42)
    assert slam.slot(42) == slot == 2
    samples = rng.multivariate_normal(x, P, size=200_000)
    zs = z + rng.multivariate_normal(np.zeros(2), R, size=len(samples))
    new = SENSOR.inverse(samples[:, :3], zs)
    joint = np.cov(np.column_stack([samples, new]).T)
    n = len(x)
    np.testing.assert_allclose(slam.cov[n:, : n + 2], joint[n:, :], atol=0.004)
    np.testing.assert_allclose(slam.mean[n:], SENSOR.inverse(x[:3], z))


def test_inverse_and_measurement_jacobians_match_finite_differences():
    x, z = np.array([1.0, 2.0, 0.7]), np.array([4.0, -0.3])
    L_x, L_z = SENSOR.inverse_jacobians(x, z)
    np.testing.assert_allclose(L_x, numerical_jacobian(lambda s: SENSOR.inverse(s, z), x), atol=1e-7)
    np.testing.assert_allclose(L_z, numerical_jacobian(lambda q: SENSOR.inverse(x, q), z), atol=1e-7)
    lm = SENSOR.inverse(x, z)
    H_x, H_l = SENSOR.jacobians(x, lm)
    fd = numerical_jacobian(lambda s: SENSOR.h(s[:3], s[3:]), np.r_[x, lm], diff=SENSOR.residual)
    np.testing.assert_allclose(np.hstack([H_x, H_l]), fd, atol=1e-7)


def test_mahalanobis_matches_dense_innovation_covariances():
    rng = np.random.default_rng(4)
    slam = _random_slam(rng)
    x, P = slam.mean, slam.cov
    Z = np.array([[3.0, 0.2], [4.0, -0.4]])
    d2 = slam.mahalanobis(Z)
    for j in range(slam.size):
        H = numerical_jacobian(lambda s, j=j: _dense_h(s, j), x, diff=SENSOR.residual)
        S = H @ P @ H.T + R
        for i, z in enumerate(Z):
            nu = SENSOR.residual(z, _dense_h(x, j))
            assert d2[i, j] == pytest.approx(nu @ np.linalg.solve(S, nu), rel=1e-6)


def test_removal_is_marginalization():
    rng = np.random.default_rng(5)
    slam = _random_slam(rng)
    x, P = slam.mean.copy(), slam.cov.copy()
    slam.remove_landmarks([1, 4])
    keep = np.r_[0:3, 3:5, 7:11, 13:15]
    np.testing.assert_array_equal(slam.mean, x[keep])
    np.testing.assert_array_equal(slam.cov, P[np.ix_(keep, keep)])
    assert slam.size == 4


def test_gated_update_leaves_the_belief():
    rng = np.random.default_rng(6)
    slam = _random_slam(rng)
    x, P = slam.mean.copy(), slam.cov.copy()
    z = _dense_h(x, 0) + np.array([5.0, 0.0])
    info = slam.update(0, z, gate=0.99)
    assert not info.accepted and info.nis > 9.21
    assert np.array_equal(slam.mean, x) and np.array_equal(slam.cov, P)
    assert wrap(slam.mean[2]) == slam.mean[2]


def test_bad_inputs_raise_input_errors():
    with pytest.raises(InputError, match="pose"):
        EkfSlam([0.0, 0.0], np.eye(3), SENSOR, R)
    with pytest.raises(InputError, match="R"):
        EkfSlam([0.0, 0.0, 0.0], np.eye(3), SENSOR, np.eye(3))
    with pytest.raises(InputError, match="pose_cov"):
        EkfSlam([0.0, 0.0, 0.0], np.ones((3, 2)), SENSOR, R)


def test_known_association_skips_unidentified_readings():
    slam = EkfSlam([0.0, 0.0, 0.0], np.eye(3) * 1e-4, SENSOR, R)
    used, new, rejected = slam.observe_known([5, -1, 6], [[3.0, 0.1], [4.0, 0.2], [2.0, -0.5]])
    assert (used, new, rejected) == (0, 2, 0)
    assert slam.size == 2 and list(slam.labels) == [5, 6]
    used, new, _ = slam.observe_known([6, -1], [[2.0, -0.5], [1.0, 1.0]])
    assert (used, new, slam.size) == (1, 0, 2)
