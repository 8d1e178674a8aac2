"""The filter covariance converges to the Riccati solution (12.40), computed here by scipy directly."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import solve_discrete_are

from locmap import Gaussian, InputError
from locmap.estimation import kalman
from locmap.estimation.linear_gaussian import constant_velocity


def systems():
    cv = constant_velocity(dim=2, dt=0.5, q=0.3, r=0.8)
    yield cv.F, cv.H, cv.Q, cv.R
    rng = np.random.default_rng(11)
    for _ in range(3):
        n, k = 4, 2
        A = rng.normal(size=(n, n))
        F = A / np.max(np.abs(np.linalg.eigvals(A))) * 1.05  # unstable but detectable
        G = rng.normal(size=(n, n))
        yield F, rng.normal(size=(k, n)), G @ G.T / n + 0.01 * np.eye(n), np.diag(rng.uniform(0.2, 2.0, k))


@pytest.mark.parametrize("system", list(systems()), ids=["cv", "rand0", "rand1", "rand2"])
def test_filter_converges_to_dare(system):
    F, H, Q, R = system
    P_ref = solve_discrete_are(F.T, H.T, Q, R)
    n = F.shape[0]
    kf = kalman.KalmanFilter(F, H, Q, R, Gaussian(np.zeros(n), 100.0 * np.eye(n)))
    z = np.zeros(H.shape[0])
    for _ in range(1000):
        kf.predict()
        kf.update(z)
    filtered = kf.cov
    assert np.abs(filtered - filtered.T).max() <= 1e-12 * np.abs(filtered).max()  # no runaway asymmetry
    kf.predict()
    np.testing.assert_allclose(kf.cov, P_ref, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(kalman.steady_state_covariance(F, H, Q, R), P_ref, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(kalman.steady_state_covariance(F, H, Q, R, "filtered"), filtered, rtol=1e-8)


def test_undetectable_model_is_refused():
    F = np.diag([1.1, 0.5])
    H = np.array([[0.0, 1.0]])  # the unstable mode 1.1 is never seen
    with pytest.raises(InputError, match="not detectable.*1.1"):
        kalman.steady_state_covariance(F, H, np.eye(2), np.eye(1))


def test_unstabilizable_model_is_refused():
    F = np.diag([1.0, 0.5])
    Q = np.diag([0.0, 1.0])  # the marginally stable mode gets no process noise
    with pytest.raises(InputError, match="not stabilizable"):
        kalman.steady_state_covariance(F, np.eye(2), Q, np.eye(2))


def test_singular_R_is_refused():
    with pytest.raises(InputError, match="R must be positive definite"):
        kalman.steady_state_covariance(np.eye(2) * 0.5, np.eye(2), np.eye(2), np.diag([1.0, 0.0]))
